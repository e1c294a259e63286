"""Pose assembly for the procedural body: Euler angles for the upper body, analytic two-bone leg
IK for the legs (so planted feet stay exactly where they were put), then forward kinematics.

Everything is batched over frames (or bodies) and differentiable, so the grasp optimiser uses
the same leg IK as the motion generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

from graspgen.body.procedural import ProceduralBody, ProceduralOutput
from graspgen.geometry.rotations import euler_to_matrix, rotation_about_z

__all__ = [
    "LegTargets",
    "pose_body",
    "leg_ik",
    "flat_foot_rotation",
    "heading_vector",
    "reachable_pelvis_height",
    "LEGS",
]

# (hip, knee, ankle, foot) joint indices per side.
LEGS = {"left": (1, 4, 7, 10), "right": (2, 5, 8, 11)}


def heading_vector(yaw: Tensor) -> Tensor:
    """``(..., 3)`` facing direction on the floor for yaw ``(...)`` (yaw 0 faces +y)."""
    return torch.stack([-torch.sin(yaw), torch.cos(yaw), torch.zeros_like(yaw)], dim=-1)


def flat_foot_rotation(yaw: Tensor, pitch: Tensor | None = None) -> Tensor:
    """World rotation of a foot: yaw about z, then optional toe-down pitch. ``(...)`` → ``(..., 3, 3)``."""
    rz = rotation_about_z(yaw.reshape(-1)).reshape(*yaw.shape, 3, 3)
    if pitch is None:
        return rz
    zeros = torch.zeros_like(pitch)
    rx = euler_to_matrix(torch.stack([pitch, zeros, zeros], dim=-1))
    return rz @ rx


@dataclass
class LegTargets:
    """Where the legs must put the feet, per body.

    Attributes:
        ankle: ``(B, 2, 3)`` world ankle positions (left, right).
        foot_rotation: ``(B, 2, 3, 3)`` world rotation of each ankle bone (flat: a yaw).
        knee_direction: ``(B, 2, 3)`` the direction the kneecap should point (usually the foot's forward).
    """

    ankle: Tensor
    foot_rotation: Tensor
    knee_direction: Tensor


def leg_ik(
    hip: Tensor, ankle: Tensor, knee_dir: Tensor, thigh: Tensor, shin: Tensor, max_reach: float = 0.999
) -> tuple[Tensor, Tensor, Tensor]:
    """Two-bone IK for a straight-in-rest leg (thigh and shin along −z at rest).

    Args:
        hip: ``(B, 3)`` world hip; ankle: ``(B, 3)`` world ankle target.
        knee_dir: ``(B, 3)`` preferred kneecap direction.
        thigh, shin: ``(B,)`` bone lengths.
        max_reach: the leg is never stretched beyond this fraction of its length.

    Returns:
        ``hip_world (B, 3, 3)`` the thigh's world rotation, ``knee_flex (B,)`` (≤ 0, the knee's
        Euler α) and ``reach (B,)`` = hip–ankle distance / leg length (> max_reach: target not reached).
    """
    d = ankle - hip
    dist = d.norm(dim=-1)
    total = thigh + shin
    reach = dist / total
    lo = (thigh - shin).abs() + 1e-4
    dc = torch.minimum(torch.maximum(dist, lo), total * max_reach)
    u = d / dist.clamp_min(1e-9)[:, None]
    v = knee_dir - (knee_dir * u).sum(-1, keepdim=True) * u
    v = torch.nn.functional.normalize(v, dim=-1, eps=1e-9)
    cos_hip = ((thigh**2 + dc**2 - shin**2) / (2 * thigh * dc)).clamp(-1, 1)
    sin_hip = (1 - cos_hip**2).clamp_min(1e-12).sqrt()
    cos_knee = ((thigh**2 + shin**2 - dc**2) / (2 * thigh * shin)).clamp(-1, 1)
    knee_flex = -(torch.pi - torch.acos(cos_knee.clamp(-1 + 1e-7, 1 - 1e-7)))
    t = cos_hip[:, None] * u + sin_hip[:, None] * v  # thigh direction (hip → knee)
    fwd = -sin_hip[:, None] * u + cos_hip[:, None] * v  # kneecap direction, ⟂ thigh
    up = -t
    right = torch.cross(fwd, up, dim=-1)
    return torch.stack([right, fwd, up], dim=-1), knee_flex, reach


def reachable_pelvis_height(
    body: ProceduralBody,
    root_rotation: Tensor,
    pelvis_xy: Tensor,
    ankle: Tensor,
    betas: Tensor | None = None,
    reach: float = 0.99,
) -> Tensor:
    """``(B,)`` the highest pelvis at which both ankle targets stay within ``reach`` of the legs'
    length.

    Args:
        root_rotation: ``(B, 3, 3)`` pelvis orientations; pelvis_xy: ``(B, 2)``;
        ankle: ``(B, 2, 3)`` ankle targets (left, right); betas: ``(B, 4)`` or ``None``.
    """
    b = root_rotation.shape[0]
    off, _, _ = body.scaled_offsets(betas, b)
    off = off.to(root_rotation)
    best = torch.full((b,), torch.inf, dtype=root_rotation.dtype, device=root_rotation.device)
    for s, (hip_j, knee_j, ankle_j, _) in enumerate(LEGS.values()):
        hip = (root_rotation @ off[:, hip_j, :, None])[..., 0]
        length = (off[:, knee_j].norm(dim=-1) + off[:, ankle_j].norm(dim=-1)) * reach
        dh = (pelvis_xy + hip[:, :2] - ankle[:, s, :2]).norm(dim=-1)
        vertical = (length.square() - dh.square()).clamp_min(1e-6).sqrt()
        best = torch.minimum(best, ankle[:, s, 2] + vertical - hip[:, 2])
    return best


def pose_body(
    body: ProceduralBody,
    angles: Tensor,
    pelvis: Tensor,
    legs: LegTargets | None = None,
    betas: Tensor | None = None,
    return_vertices: bool = False,
) -> tuple[ProceduralOutput, Tensor, Tensor]:
    """Forward kinematics with the legs solved by IK.

    Args:
        angles: ``(B, 52, 3)`` Euler angles; the leg joints' entries are ignored when ``legs`` is given.
        pelvis: ``(B, 3)`` world pelvis position.
        legs: foot targets; ``None`` uses ``angles`` for the legs too.
        betas: ``(B, 4)`` shape.

    Returns:
        ``(output, local_rotations (B, 52, 3, 3), reach (B, 2))``.
    """
    b = angles.shape[0]
    rot = euler_to_matrix(angles)
    rest_pelvis = body.rest_pelvis_height(betas, b).to(angles.dtype)
    transl = pelvis - torch.stack([torch.zeros_like(rest_pelvis), torch.zeros_like(rest_pelvis), rest_pelvis], -1)
    reach = torch.zeros(b, 2, dtype=angles.dtype, device=angles.device)
    if legs is not None:
        off, _, _ = body.scaled_offsets(betas, b)
        off = off.to(angles.dtype)
        g_pelvis = rot[:, 0]
        replaced = list(rot.unbind(1))
        for s, (hip_j, knee_j, ankle_j, _foot_j) in enumerate(LEGS.values()):
            hip = pelvis + (g_pelvis @ off[:, hip_j, :, None])[..., 0]
            thigh = off[:, knee_j].norm(dim=-1)
            shin = off[:, ankle_j].norm(dim=-1)
            g_hip, flex, r = leg_ik(hip, legs.ankle[:, s], legs.knee_direction[:, s], thigh, shin)
            zeros = torch.zeros_like(flex)
            r_knee = euler_to_matrix(torch.stack([flex, zeros, zeros], -1))
            g_knee = g_hip @ r_knee
            replaced[hip_j] = g_pelvis.transpose(-1, -2) @ g_hip
            replaced[knee_j] = r_knee
            replaced[ankle_j] = g_knee.transpose(-1, -2) @ legs.foot_rotation[:, s]
            reach[:, s] = r
        rot = torch.stack(replaced, 1)
    out = body.forward_rotations(rot, transl, betas, return_vertices=return_vertices)
    return out, rot, reach
