"""The arm-direction solver of the synthetic motions; the gait blocks (easing, footstep plans,
the pelvis-height limit) live in :mod:`graspgen.body.gait`.

Arrays here are numpy ``float64``; the kinematics are torch.
"""

from __future__ import annotations

import numpy as np
import torch

from graspgen.geometry.rotations import euler_to_matrix

__all__ = ["arm_angles"]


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
