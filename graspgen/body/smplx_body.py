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

__all__ = [
    "SMPLXBody",
    "SMPLXModelNotFoundError",
    "find_smplx_file",
    "smplx_full_pose",
    "smplx_shape",
    "smplx_shape_dirs",
    "SMPLX_ENV_VAR",
]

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


def smplx_full_pose(
    model,
    batch: int,
    global_orient: Tensor,
    body_pose: Tensor,
    left_hand_pose: Tensor | None = None,
    right_hand_pose: Tensor | None = None,
    jaw_pose: Tensor | None = None,
    leye_pose: Tensor | None = None,
    reye_pose: Tensor | None = None,
) -> Tensor:
    """The ``(B, 165)`` axis-angle pose of all 55 SMPL-X joints, as ``smplx.SMPLX`` builds it.

    Joint order: root (``global_orient``), body joints 1–21, jaw, left eye, right eye, 15 left-hand
    joints, 15 right-hand joints. Hand PCA coefficients go through the model's hand components
    and the hand mean (``pose_mean``, zero with ``flat_hand_mean``) is added. Both
    :class:`SMPLXBody` and :class:`~graspgen.body.fast_markers.MarkerSMPLX` pose with it.

    Args:
        model: anything with the ``smplx.SMPLX`` attributes ``shapedirs`` (dtype and device),
            ``use_pca``, ``num_pca_comps``, ``pose_mean`` and, with PCA, ``left_hand_components``
            and ``right_hand_components`` (an ``smplx.SMPLX`` or a :class:`MarkerSMPLX`).
        batch: ``B``.
        global_orient: ``(B, 3)``; body_pose ``(B, 63)``; hands ``(B, 45)`` or ``(B, num_pca_comps)``;
            jaw/eyes ``(B, 3)``; omitted parts are zero.

    Raises:
        ValueError: ``body_pose`` is not ``(B, 63)``.
    """
    dtype, device = model.shapedirs.dtype, model.shapedirs.device
    hand_dim = model.num_pca_comps if model.use_pca else 45

    def part(x: Tensor | None, n: int) -> Tensor:
        return torch.zeros(batch, n, dtype=dtype, device=device) if x is None else x.reshape(batch, n)

    if body_pose.shape != (batch, 63):
        raise ValueError(f"body_pose must be (B, 63) = ({batch}, 63), got {tuple(body_pose.shape)}")
    lh, rh = part(left_hand_pose, hand_dim), part(right_hand_pose, hand_dim)
    if model.use_pca:
        lh, rh = lh @ model.left_hand_components, rh @ model.right_hand_components
    pose = torch.cat(
        [part(global_orient, 3), body_pose, part(jaw_pose, 3), part(leye_pose, 3), part(reye_pose, 3), lh, rh],
        dim=1,
    )
    return pose + model.pose_mean


def smplx_shape(model, batch: int, betas: Tensor | None = None, expression: Tensor | None = None) -> Tensor:
    """The ``(B, S)`` shape coefficients of a forward pass: betas then expression, the order of
    :func:`smplx_shape_dirs`' columns. Omitted parts are zero; ``(num_betas,)`` betas are shared by
    the batch.

    Args:
        model: as for :func:`smplx_full_pose`, with ``num_betas`` and ``num_expression_coeffs``.
        batch: ``B``.
    """
    dtype, device = model.shapedirs.dtype, model.shapedirs.device
    if betas is None:
        betas = torch.zeros(batch, model.num_betas, dtype=dtype, device=device)
    elif betas.dim() == 1:
        betas = betas.expand(batch, -1)
    if expression is None:
        expression = torch.zeros(batch, model.num_expression_coeffs, dtype=dtype, device=device)
    return torch.cat([betas, expression], dim=-1)


def smplx_shape_dirs(model) -> Tensor:
    """``(V, 3, S)`` blend shapes of an ``smplx.SMPLX`` module: its shape then its expression
    directions (what :func:`smplx_shape`'s coefficients weigh)."""
    return torch.cat([model.shapedirs, model.expr_dirs], dim=-1)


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
        full_pose = smplx_full_pose(
            m, b, global_orient, body_pose, left_hand_pose, right_hand_pose, jaw_pose, leye_pose, reye_pose
        )
        shape = smplx_shape(m, b, betas, expression)
        if transl is None:
            transl = torch.zeros(b, 3, dtype=m.shapedirs.dtype, device=m.shapedirs.device)
        vertices, joints = lbs(
            shape, full_pose, m.v_template, smplx_shape_dirs(m), m.posedirs, m.J_regressor, m.parents, m.lbs_weights
        )
        vertices = vertices + transl[:, None]
        joints = joints[:, :NUM_JOINTS] + transl[:, None]
        markers = vertices[:, self.marker_vertex_ids]
        return BodyOutput(joints=joints, markers=markers, vertices=vertices if return_vertices else None)
