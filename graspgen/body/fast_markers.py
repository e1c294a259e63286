"""Marker-only SMPL-X forward pass.

The full SMPL-X forward poses all 10,475 vertices; preprocessing keeps 143 of them. Linear blend
skinning is separable per vertex, so shape and pose blend shapes and skinning can be restricted to
the marker vertices. The joints need the shaped template only through the joint regressor, and
``J_regressor @ (v_template + shapedirs @ β) = J_template + J_shapedirs @ β`` with both terms
precomputed once, so no full-mesh quantity is touched per body. The kinematic chain is evaluated
level by level (all joints of one tree depth in one batched matmul) instead of joint by joint.

The result equals the ``smplx`` forward pass at the marker vertex ids up to float32 rounding
(tested ≤ 1e-5 m); ``benchmarks/bench_markers.py`` measures the speed-up.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from torch import Tensor

from graspgen.body.joints import NUM_JOINTS
from graspgen.body.model import BodyModel, BodyOutput
from graspgen.body.smplx_body import SMPLXBody, smplx_full_pose, smplx_shape, smplx_shape_dirs
from graspgen.geometry.rotations import axis_angle_to_matrix

__all__ = ["MarkerSMPLX", "smplx_full_pose"]


class MarkerSMPLX(BodyModel):
    """SMPL-X posing only the marker vertices; same arguments and outputs as :class:`SMPLXBody`.

    Build it like :class:`SMPLXBody` (``MarkerSMPLX(model_dir, gender=..., use_pca=...,
    v_template=...)``) or from an existing body with :meth:`from_body`. ``forward`` returns
    :class:`BodyOutput` with ``joints (B, 22, 3)`` and ``markers (B, N, 3)``, never vertices.

    Args:
        vertex_ids: ``(K,)`` extra vertex ids to pose besides the markers (returned as
            ``BodyOutput.vertices (B, K, 3)``); ``None`` for markers only.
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
        vertex_ids: Tensor | np.ndarray | None = None,
        _body: SMPLXBody | None = None,
    ) -> None:
        super().__init__()
        body = _body or SMPLXBody(
            model_dir,
            gender=gender,
            num_betas=num_betas,
            num_expression_coeffs=num_expression_coeffs,
            use_pca=use_pca,
            num_pca_comps=num_pca_comps,
            flat_hand_mean=flat_hand_mean,
            v_template=v_template,
            marker_set=marker_set,
        )
        m = body.smplx
        self.model_path = body.model_path
        self.marker_set = body.marker_set
        self.num_betas = m.num_betas
        self.num_expression_coeffs = m.num_expression_coeffs
        self.use_pca, self.num_pca_comps = m.use_pca, m.num_pca_comps
        self.num_markers_posed = len(self.marker_set)
        ids = self.marker_set.vertex_ids.long()
        if vertex_ids is not None:
            ids = torch.cat([ids, torch.as_tensor(np.asarray(vertex_ids), dtype=torch.long)])
        num_vertices = m.v_template.shape[0]
        if num_vertices != m.shapedirs.shape[0]:
            raise ValueError(
                f"{self.model_path}: v_template has {num_vertices} vertices, "
                f"the model's blend shapes have {m.shapedirs.shape[0]}"
            )
        if int(ids.max()) >= num_vertices:
            raise ValueError(f"{self.model_path}: vertex id {int(ids.max())} out of range for {num_vertices} vertices")

        shapedirs = smplx_shape_dirs(m)  # (V, 3, S)
        v_template_full = m.v_template
        regressor = m.J_regressor  # (55, V)
        # posedirs is stored as (486, V * 3): vertex v owns columns 3v, 3v+1, 3v+2.
        cols = (ids[:, None] * 3 + torch.arange(3)).reshape(-1)
        self.register_buffer("v_template", v_template_full[ids].clone())
        self.register_buffer("shapedirs", shapedirs[ids].clone())
        self.register_buffer("posedirs", m.posedirs[:, cols].clone())
        self.register_buffer("lbs_weights", m.lbs_weights[ids].clone())
        self.register_buffer("joint_template", regressor @ v_template_full)  # (55, 3)
        self.register_buffer("joint_shapedirs", torch.einsum("jv,vcs->jcs", regressor, shapedirs))  # (55, 3, S)
        # Hand PCA and pose mean, for smplx_full_pose.
        self.register_buffer("pose_mean", m.pose_mean.clone())
        if m.use_pca:
            self.register_buffer("left_hand_components", m.left_hand_components.clone())
            self.register_buffer("right_hand_components", m.right_hand_components.clone())
        parents = m.parents.long().clone()
        parents[0] = -1
        self.register_buffer("parents", parents)
        self._levels = _tree_levels(parents.tolist())

    @classmethod
    def from_body(cls, body: SMPLXBody, vertex_ids: Tensor | np.ndarray | None = None) -> MarkerSMPLX:
        """Share the model files (and subject template) of an :class:`SMPLXBody`."""
        return cls(_body=body, vertex_ids=vertex_ids)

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
    ) -> BodyOutput:
        """Pose bodies; arguments as :meth:`SMPLXBody.forward`.

        Returns:
            :class:`BodyOutput` with ``joints (B, 22, 3)``, ``markers (B, N, 3)`` and, when extra
            ``vertex_ids`` were given, ``vertices (B, K, 3)`` at those ids.
        """
        b = global_orient.shape[0]
        pose = smplx_full_pose(
            self, b, global_orient, body_pose, left_hand_pose, right_hand_pose, jaw_pose, leye_pose, reye_pose
        )
        joints, points = self.pose_points(smplx_shape(self, b, betas, expression), pose)
        if transl is not None:
            joints = joints + transl[:, None]
            points = points + transl[:, None]
        n = self.num_markers_posed
        return BodyOutput(
            joints=joints[:, :NUM_JOINTS],
            markers=points[:, :n],
            vertices=points[:, n:] if points.shape[1] > n else None,
        )

    def pose_points(self, shape: Tensor, pose: Tensor) -> tuple[Tensor, Tensor]:
        """Linear blend skinning of the kept vertices.

        Args:
            shape: ``(B, S)`` betas then expression coefficients.
            pose: ``(B, 165)`` axis-angle of the 55 joints (pose mean included).

        Returns:
            ``joints (B, 55, 3)`` and ``points (B, K, 3)``, without translation.
        """
        b = shape.shape[0]
        rot = axis_angle_to_matrix(pose.reshape(b, -1, 3))  # (B, 55, 3, 3)
        rest_joints = self.joint_template + torch.einsum("jcs,bs->bjc", self.joint_shapedirs, shape)  # (B, 55, 3)
        v_shaped = self.v_template + torch.einsum("vcs,bs->bvc", self.shapedirs, shape)  # (B, K, 3)
        eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
        pose_feature = (rot[:, 1:] - eye).reshape(b, -1)  # (B, 486)
        v_posed = v_shaped + (pose_feature @ self.posedirs).reshape(b, -1, 3)
        world_rot, world_joints = self._chain(rot, rest_joints)
        # Skinning transform of joint j: x ↦ R_j x + (p_j − R_j J_j) with J_j its rest position.
        offset = world_joints - torch.einsum("bjcd,bjd->bjc", world_rot, rest_joints)
        transform = torch.cat([world_rot, offset[..., None]], dim=-1).reshape(b, -1, 12)  # (B, 55, 12)
        per_vertex = torch.einsum("vj,bjk->bvk", self.lbs_weights, transform).reshape(b, -1, 3, 4)
        points = torch.einsum("bvcd,bvd->bvc", per_vertex[..., :3], v_posed) + per_vertex[..., 3]
        return world_joints, points

    def _chain(self, rot: Tensor, rest_joints: Tensor) -> tuple[Tensor, Tensor]:
        """World rotations ``(B, 55, 3, 3)`` and positions ``(B, 55, 3)`` of the posed joints."""
        world_rot = torch.empty_like(rot)
        world_pos = torch.empty_like(rest_joints)
        world_rot[:, 0] = rot[:, 0]
        world_pos[:, 0] = rest_joints[:, 0]
        for joints, parents in self._levels:
            p_rot = world_rot[:, parents]
            bone = rest_joints[:, joints] - rest_joints[:, parents]
            world_rot[:, joints] = p_rot @ rot[:, joints]
            world_pos[:, joints] = world_pos[:, parents] + torch.einsum("bjcd,bjd->bjc", p_rot, bone)
        return world_rot, world_pos


def _tree_levels(parents: list[int]) -> list[tuple[list[int], list[int]]]:
    """Joints grouped by depth below the root: ``[(joint ids, their parent ids), ...]``."""
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        if parents[j] >= j:
            raise ValueError("kinematic tree must list parents before children")
        depth[j] = depth[parents[j]] + 1
    levels = []
    for d in range(1, max(depth) + 1):
        joints = [j for j in range(len(parents)) if depth[j] == d]
        levels.append((joints, [parents[j] for j in joints]))
    return levels
