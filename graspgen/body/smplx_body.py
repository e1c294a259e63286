"""SMPL-X backend on the ``smplx`` package, reading the user's own model files.

The model files are licensed (https://smpl-x.is.tue.mpg.de) and never shipped. Point graspgen
at them with ``model_dir=`` or the ``GRASPGEN_SMPLX_DIR`` environment variable; either may be the
folder holding ``SMPLX_NEUTRAL.npz`` or its parent (the layout ``<dir>/smplx/SMPLX_NEUTRAL.npz``
that ``smplx.create`` expects).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from graspgen.body.joints import NUM_JOINTS
from graspgen.body.markers import MarkerSet, load_marker_set
from graspgen.body.model import BodyModel, BodyOutput

__all__ = ["SMPLXBody", "SMPLXModelNotFoundError", "find_smplx_file", "SMPLX_ENV_VAR"]

SMPLX_ENV_VAR = "GRASPGEN_SMPLX_DIR"
SMPLX_URL = "https://smpl-x.is.tue.mpg.de"
GENDERS = ("neutral", "male", "female")


class SMPLXModelNotFoundError(FileNotFoundError):
    """The SMPL-X model file is not where graspgen looked for it."""


def find_smplx_file(model_dir: str | os.PathLike | None, gender: str = "neutral", ext: str = "npz") -> Path:
    """Resolve ``SMPLX_<GENDER>.<ext>`` from ``model_dir`` or ``$GRASPGEN_SMPLX_DIR``.

    Raises:
        ValueError: unknown gender.
        SMPLXModelNotFoundError: no folder given, or the file is in neither ``<dir>`` nor
            ``<dir>/smplx``; the message names the file, where to get it and where to put it.
    """
    gender = str(gender).lower()
    if gender not in GENDERS:
        raise ValueError(f"unknown SMPL-X gender {gender!r}; expected one of {GENDERS}")
    filename = f"SMPLX_{gender.upper()}.{ext}"
    source = "model_dir"
    if model_dir is None:
        model_dir = os.environ.get(SMPLX_ENV_VAR)
        source = f"${SMPLX_ENV_VAR}"
    if not model_dir:
        raise SMPLXModelNotFoundError(
            f"No SMPL-X model folder given: pass model_dir=... or set ${SMPLX_ENV_VAR}. "
            f"graspgen needs {filename}; download the SMPL-X model files from {SMPLX_URL} "
            f"(free registration) and put them at <dir>/smplx/{filename}."
        )
    root = Path(model_dir).expanduser()
    candidates = [root / filename, root / "smplx" / filename]
    for path in candidates:
        if path.is_file():
            return path
    raise SMPLXModelNotFoundError(
        f"SMPL-X model file not found: looked for {candidates[0]} and {candidates[1]} "
        f"(folder from {source}). Download the SMPL-X model files from {SMPLX_URL} "
        f"(free registration) and put {filename} at {candidates[1]}."
    )


class SMPLXBody(BodyModel):
    """Batched SMPL-X forward passes returning the 22 body joints and the markers.

    One ``smplx.SMPLX`` module holds the model's buffers; the forward pass calls
    ``smplx.lbs.lbs`` on them with whatever batch size it is given (``smplx``'s own forward
    only accepts the batch size the module was built with).

    Args:
        model_dir: folder with the model files, or ``None`` for ``$GRASPGEN_SMPLX_DIR``.
        gender: ``"neutral"``, ``"male"`` or ``"female"``.
        num_betas: shape coefficients used (10 for AMASS/GRAB).
        num_expression_coeffs: expression coefficients.
        use_pca: hand poses as PCA coefficients (GRAB) instead of 15×3 axis-angle (AMASS).
        num_pca_comps: number of hand PCA components when ``use_pca``.
        flat_hand_mean: hand poses relative to a flat hand (AMASS) instead of the mean hand.
        v_template: ``(V, 3)`` subject-specific template (GRAB subject meshes).
        marker_set: marker set name.
    """

    def __init__(
        self,
        model_dir: str | os.PathLike | None = None,
        gender: str = "neutral",
        num_betas: int = 10,
        num_expression_coeffs: int = 10,
        use_pca: bool = False,
        num_pca_comps: int = 12,
        flat_hand_mean: bool = True,
        v_template: np.ndarray | Tensor | None = None,
        marker_set: str = "f15_p22",
    ) -> None:
        super().__init__()
        import smplx  # heavy import, only when a model is built

        self.model_path = find_smplx_file(model_dir, gender)
        kwargs = {}
        if v_template is not None:
            kwargs["v_template"] = torch.as_tensor(np.asarray(v_template), dtype=torch.float32)
        self.smplx = smplx.SMPLX(
            str(self.model_path),
            gender=gender,
            num_betas=num_betas,
            num_expression_coeffs=num_expression_coeffs,
            use_pca=use_pca,
            num_pca_comps=num_pca_comps,
            flat_hand_mean=flat_hand_mean,
            batch_size=1,
            ext=self.model_path.suffix.lstrip("."),
            **kwargs,
        )
        self.marker_set: MarkerSet = load_marker_set(marker_set)
        num_vertices = self.smplx.v_template.shape[0]
        if int(self.marker_set.vertex_ids.max()) >= num_vertices:
            raise ValueError(
                f"{self.model_path}: v_template has {num_vertices} vertices, fewer than marker set {marker_set!r} needs"
            )
        self.register_buffer("marker_vertex_ids", self.marker_set.vertex_ids.clone(), persistent=False)

    @property
    def faces(self) -> Tensor:
        """``(F, 3)`` triangle indices."""
        return self.smplx.faces_tensor

    @property
    def num_betas(self) -> int:
        return self.smplx.num_betas

    @property
    def hand_pose_dim(self) -> int:
        return self.smplx.num_pca_comps if self.smplx.use_pca else 45

    def forward(
        self,
        global_orient: Tensor,
        body_pose: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        left_hand_pose: Tensor | None = None,
        right_hand_pose: Tensor | None = None,
        jaw_pose: Tensor | None = None,
        leye_pose: Tensor | None = None,
        reye_pose: Tensor | None = None,
        expression: Tensor | None = None,
        return_vertices: bool = False,
    ) -> BodyOutput:
        """Pose bodies.

        Args:
            global_orient: ``(B, 3)`` root axis-angle.
            body_pose: ``(B, 63)`` axis-angle of joints 1–21.
            transl: ``(B, 3)``; zeros when omitted.
            betas: ``(B, num_betas)`` or ``(num_betas,)``; zeros when omitted.
            left_hand_pose, right_hand_pose: ``(B, 45)``, or ``(B, num_pca_comps)`` with PCA.
            jaw_pose, leye_pose, reye_pose: ``(B, 3)``.
            expression: ``(B, num_expression_coeffs)``.
            return_vertices: also return all vertices.

        Returns:
            :class:`BodyOutput` with joints ``(B, 22, 3)`` and markers ``(B, N, 3)``.
        """
        from smplx.lbs import lbs

        m = self.smplx
        b = global_orient.shape[0]
        dtype, device = m.shapedirs.dtype, m.shapedirs.device

        def zeros(n: int) -> Tensor:
            return torch.zeros(b, n, dtype=dtype, device=device)

        if body_pose.shape != (b, 63):
            raise ValueError(f"body_pose must be (B, 63) = ({b}, 63), got {tuple(body_pose.shape)}")
        if betas is None:
            betas = zeros(m.num_betas)
        elif betas.dim() == 1:
            betas = betas.expand(b, -1)
        transl = zeros(3) if transl is None else transl
        lh = zeros(self.hand_pose_dim) if left_hand_pose is None else left_hand_pose
        rh = zeros(self.hand_pose_dim) if right_hand_pose is None else right_hand_pose
        if m.use_pca:
            lh = lh @ m.left_hand_components
            rh = rh @ m.right_hand_components
        full_pose = torch.cat(
            [
                global_orient.reshape(b, 3),
                body_pose.reshape(b, 63),
                zeros(3) if jaw_pose is None else jaw_pose,
                zeros(3) if leye_pose is None else leye_pose,
                zeros(3) if reye_pose is None else reye_pose,
                lh.reshape(b, 45),
                rh.reshape(b, 45),
            ],
            dim=1,
        )
        full_pose = full_pose + m.pose_mean
        expression = zeros(m.num_expression_coeffs) if expression is None else expression
        shape = torch.cat([betas, expression], dim=-1)
        shapedirs = torch.cat([m.shapedirs, m.expr_dirs], dim=-1)
        vertices, joints = lbs(
            shape, full_pose, m.v_template, shapedirs, m.posedirs, m.J_regressor, m.parents, m.lbs_weights
        )
        vertices = vertices + transl[:, None]
        joints = joints[:, :NUM_JOINTS] + transl[:, None]
        markers = vertices[:, self.marker_vertex_ids]
        return BodyOutput(joints=joints, markers=markers, vertices=vertices if return_vertices else None)
