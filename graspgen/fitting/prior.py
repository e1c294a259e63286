"""Pose priors for body fitting that need no licensed file.

* :class:`GaussianPosePrior`: a Gaussian over the 63-D SMPL-X body pose (axis-angle of joints
  1–21) that graspgen fits itself, from SMPL-X parameters (:meth:`GaussianPosePrior.fit`) or from
  AMASS sequence files (:meth:`GaussianPosePrior.from_amass`); saved as a small ``.npz``.
* When none is given the fit uses a weak L2 penalty on the body pose (the mean-pose Gaussian
  with identity covariance, :meth:`GaussianPosePrior.weak`).
* :func:`joint_limit_penalty`: hinge penalties keeping knees and elbows bending the anatomical way
  (SMPLify's four angle constraints) and every joint's rotation under a maximum angle.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch
from torch import Tensor

from graspgen._files import atomic_write_npz

__all__ = ["GaussianPosePrior", "joint_limit_penalty", "POSE_PRIOR_FORMAT"]

POSE_PRIOR_FORMAT = "graspgen-pose-prior/1"
BODY_POSE_DIM = 63

# SMPLify's angle prior on the SMPL(-X) body pose (63-D, joints 1–21): (index, sign) with
# sign · pose[index] ≤ 0 the anatomical side. Left/right elbow about y, left/right knee about x.
_HINGES = ((52, 1.0), (55, -1.0), (9, -1.0), (12, -1.0))
MAX_BODY_ANGLE = 2.6  # radians, any body joint
MAX_HAND_ANGLE = 2.0  # radians, any finger joint


class GaussianPosePrior:
    """``0.5 · (θ − μ)ᵀ Σ⁻¹ (θ − μ) / D`` over body poses ``θ (..., 63)``.

    Args:
        mean: ``(63,)``.
        precision_factor: ``(63, 63)`` ``L`` with ``Σ⁻¹ = L Lᵀ``.
        source: where it came from (kept in the fit's metadata).
    """

    def __init__(self, mean, precision_factor, source: str = "") -> None:
        self.mean = torch.as_tensor(np.asarray(mean), dtype=torch.float32).reshape(-1)
        self.precision_factor = torch.as_tensor(np.asarray(precision_factor), dtype=torch.float32)
        d = self.mean.shape[0]
        if d != BODY_POSE_DIM or self.precision_factor.shape != (d, d):
            raise ValueError(
                f"GaussianPosePrior: mean must be ({BODY_POSE_DIM},) and precision_factor "
                f"({BODY_POSE_DIM}, {BODY_POSE_DIM}), "
                f"got {tuple(self.mean.shape)} and {tuple(self.precision_factor.shape)}"
            )
        self.source = source

    @classmethod
    def weak(cls, std: float = 1.0) -> GaussianPosePrior:
        """Zero mean, isotropic ``std`` radians: a plain L2 penalty on the body pose."""
        return cls(np.zeros(BODY_POSE_DIM), np.eye(BODY_POSE_DIM) / std, source=f"weak L2 (std {std} rad)")

    @classmethod
    def fit(cls, body_poses, regularisation: float = 1e-2, source: str = "") -> GaussianPosePrior:
        """Mean and (shrunk) covariance of ``body_poses (N, 63)`` axis-angle rows.

        ``regularisation`` (rad²) is added to the covariance diagonal so unseen directions stay finite.
        """
        x = np.asarray(body_poses, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != BODY_POSE_DIM or len(x) < 2:
            raise ValueError(
                f"GaussianPosePrior.fit: body_poses must be (N, {BODY_POSE_DIM}) with N >= 2, got {x.shape}"
            )
        if not np.isfinite(x).all():
            raise ValueError("GaussianPosePrior.fit: body_poses contain NaN or inf")
        mean = x.mean(0)
        cov = np.cov(x, rowvar=False) + regularisation * np.eye(BODY_POSE_DIM)
        precision = np.linalg.inv(cov)
        factor = np.linalg.cholesky((precision + precision.T) / 2)
        return cls(mean, factor, source=source or f"fitted on {len(x)} poses")

    @classmethod
    def from_amass(cls, paths, stride: int = 4, regularisation: float = 1e-2) -> GaussianPosePrior:
        """Fit on the body poses of AMASS ``.npz`` files (every ``stride``-th frame)."""
        from graspgen.data.amass import read_amass

        rows, used = [], 0
        for p in paths:
            params = read_amass(p)
            if params is None:
                continue
            rows.append(params.body_pose[::stride])
            used += 1
        if not rows:
            raise ValueError("GaussianPosePrior.from_amass: no motion in the given files")
        return cls.fit(np.concatenate(rows), regularisation, source=f"fitted on {used} AMASS files")

    def __call__(self, body_pose: Tensor) -> Tensor:
        """``(..., 63)`` → ``(...)`` the prior energy (mean over dimensions)."""
        z = (body_pose - self.mean.to(body_pose)) @ self.precision_factor.to(body_pose)
        return 0.5 * (z * z).mean(-1)

    def save(self, path: str | os.PathLike) -> Path:
        arrays = {
            "mean": self.mean.numpy(),
            "precision_factor": self.precision_factor.numpy(),
            "source": np.asarray(self.source),
            "format": np.asarray(POSE_PRIOR_FORMAT),
        }
        return atomic_write_npz(path, arrays, compressed=False, what="pose prior file")

    @classmethod
    def load(cls, path: str | os.PathLike) -> GaussianPosePrior:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such pose prior file")
        with np.load(path, allow_pickle=False) as data:
            if str(data.get("format", "")) != POSE_PRIOR_FORMAT:
                raise ValueError(f"{path}: key 'format' is not {POSE_PRIOR_FORMAT!r}")
            return cls(data["mean"], data["precision_factor"], source=str(data["source"]))


def joint_limit_penalty(body_pose: Tensor, hand_poses: Tensor | None = None) -> Tensor:
    """Squared hinge penalties, ``(...)``.

    Args:
        body_pose: ``(..., 63)``: knees bend forward (x ≥ 0), elbows bend inward (left y ≤ 0,
            right y ≥ 0), and no joint rotates more than 2.6 rad.
        hand_poses: ``(..., 90)`` both hands (flat-hand relative); no finger joint beyond 2 rad.
    """
    idx = torch.tensor([i for i, _ in _HINGES], device=body_pose.device)
    sign = torch.tensor([s for _, s in _HINGES], dtype=body_pose.dtype, device=body_pose.device)
    hinge = (body_pose.index_select(-1, idx) * sign).clamp_min(0).square().sum(-1)
    angle = body_pose.reshape(*body_pose.shape[:-1], -1, 3).norm(dim=-1)
    out = hinge + (angle - MAX_BODY_ANGLE).clamp_min(0).square().sum(-1)
    if hand_poses is not None:
        hand_angle = hand_poses.reshape(*hand_poses.shape[:-1], -1, 3).norm(dim=-1)
        out = out + (hand_angle - MAX_HAND_ANGLE).clamp_min(0).square().sum(-1)
    return out
