"""Building blocks of the synthetic motions: easing, an arm-direction solver, a footstep planner
with planted feet, and the pelvis-height limit that keeps planted feet reachable.

Arrays here are numpy ``float64`` per sequence (``T`` frames); the kinematics are torch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.geometry.rotations import euler_to_matrix

__all__ = [
    "smoothstep",
    "ease_window",
    "arm_angles",
    "FootPlan",
    "plan_footsteps",
    "max_pelvis_height",
]


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x² − 2x³`` on ``[0, 1]`` (clamped): zero velocity at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def ease_window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """``(T,)`` 0 before ``start``, 1 after ``end``, eased in between (times in frames or seconds)."""
    return smoothstep((t - start) / max(end - start, 1e-9))


def arm_angles(direction: np.ndarray, flex_direction: np.ndarray, side: str) -> np.ndarray:
    """Shoulder Euler angles that point the upper arm along ``direction`` with the elbow's
    flexion plane facing ``flex_direction`` (both in the torso frame: x right, y forward, z up).

    Args:
        direction, flex_direction: ``(..., 3)``.
        side: ``"right"`` or ``"left"``.

    Returns:
        ``(..., 3)`` (α twist, β, γ) for ``R = Rz(γ) Ry(β) Rx(α)``.
    """
    d = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    w = np.array(flex_direction, dtype=np.float64)
    if side == "left":  # solve the mirrored right arm, then mirror back
        d = d * np.array([-1.0, 1.0, 1.0])
        w = w * np.array([-1.0, 1.0, 1.0])
    beta = np.arcsin(np.clip(-d[..., 2], -1.0, 1.0))
    gamma = np.arctan2(d[..., 1], d[..., 0])
    zeros = np.zeros_like(beta)
    base = euler_to_matrix(torch.from_numpy(np.stack([zeros, beta, gamma], -1))).numpy()
    a1, a2 = base[..., :, 1], base[..., :, 2]  # where the local y and z axes go
    alpha = np.arctan2((w * a2).sum(-1), (w * a1).sum(-1))
    out = np.stack([alpha, beta, gamma], -1)
    if side == "left":
        out = out * np.array([1.0, -1.0, -1.0])
    return out


@dataclass
class FootPlan:
    """Per-frame foot trajectory of both feet (left, right).

    Attributes:
        ankle: ``(T, 2, 3)`` world ankle positions.
        yaw: ``(T, 2)`` foot headings.
        planted: ``(T, 2)`` bool, the foot is on the floor and not moving.
        pitch: ``(T, 2)`` toe-down pitch during swings (0 when planted).
    """

    ankle: np.ndarray
    yaw: np.ndarray
    planted: np.ndarray
    pitch: np.ndarray


def _unwrap_to(a: float, ref: float) -> float:
    return ref + (a - ref + np.pi) % (2 * np.pi) - np.pi


def plan_footsteps(
    num_frames: int,
    start_ankle: np.ndarray,
    start_yaw: np.ndarray,
    steps: list[tuple[int, int, int, np.ndarray, float]],
    lift: float = 0.07,
    swing_pitch: float = 0.4,
) -> FootPlan:
    """Foot trajectories from a list of steps; between steps a foot stays exactly where it landed.

    Args:
        start_ankle: ``(2, 3)`` initial ankle positions; start_yaw: ``(2,)``.
        steps: ``(foot 0|1, first frame, last frame, target ankle (3,), target yaw)``; a foot's
            steps must not overlap in time.
        lift: swing height (m).
        swing_pitch: toe-down pitch at mid-swing (rad), so the ankle stays within its limits.
    """
    ankle = np.repeat(start_ankle[None].astype(np.float64), num_frames, 0)
    yaw = np.repeat(np.asarray(start_yaw, dtype=np.float64)[None], num_frames, 0)
    planted = np.ones((num_frames, 2), dtype=bool)
    pitch = np.zeros((num_frames, 2))
    current = [start_ankle[0].astype(np.float64), start_ankle[1].astype(np.float64)]
    current_yaw = [float(start_yaw[0]), float(start_yaw[1])]
    for foot, s, e, target, target_yaw in sorted(steps, key=lambda st: st[1]):
        s, e = int(s), int(min(e, num_frames - 1))
        if e <= s:
            continue
        target_yaw = _unwrap_to(float(target_yaw), current_yaw[foot])
        frames = np.arange(s, num_frames)
        u = smoothstep((frames - s) / (e - s))
        ankle[s:, foot] = current[foot] + u[:, None] * (np.asarray(target) - current[foot])
        yaw[s:, foot] = current_yaw[foot] + u * (target_yaw - current_yaw[foot])
        span = np.arange(s, e + 1)
        bump = np.sin(np.pi * (span - s) / (e - s))
        ankle[span, foot, 2] += lift * bump
        pitch[span, foot] = -swing_pitch * bump
        planted[s + 1 : e, foot] = False
        current[foot] = np.asarray(target, dtype=np.float64)
        current_yaw[foot] = target_yaw
    return FootPlan(ankle=ankle, yaw=yaw, planted=planted, pitch=pitch)


def max_pelvis_height(
    body: ProceduralBody,
    root_angles: np.ndarray,
    pelvis_xy: np.ndarray,
    ankle: np.ndarray,
    betas: np.ndarray | None = None,
    reach: float = 0.99,
) -> np.ndarray:
    """``(T,)`` highest pelvis at which both ankle targets stay within ``reach`` of the leg length.

    Args:
        root_angles: ``(T, 3)`` pelvis Euler angles; pelvis_xy: ``(T, 2)``; ankle: ``(T, 2, 3)``.
    """
    t = root_angles.shape[0]
    b = None if betas is None else torch.as_tensor(betas, dtype=torch.float32).reshape(1, -1).expand(t, -1)
    off, _, _ = body.scaled_offsets(b, t)
    off = off.double().numpy()
    rot = euler_to_matrix(torch.from_numpy(root_angles)).numpy()
    best = np.full(t, np.inf)
    for s, (hip_j, knee_j, ankle_j) in enumerate(((1, 4, 7), (2, 5, 8))):
        hip_rel = np.einsum("tij,tj->ti", rot, off[:, hip_j])
        length = (np.linalg.norm(off[:, knee_j], axis=-1) + np.linalg.norm(off[:, ankle_j], axis=-1)) * reach
        dh = np.linalg.norm(pelvis_xy + hip_rel[:, :2] - ankle[:, s, :2], axis=-1)
        vertical = np.sqrt(np.clip(length**2 - dh**2, 1e-6, None))
        best = np.minimum(best, ankle[:, s, 2] + vertical - hip_rel[:, 2])
    return best
