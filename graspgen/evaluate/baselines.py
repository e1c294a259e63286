"""Baselines that every evaluation computes in the same run (docs/metrics.md, docs/metrics.md).

- **Linear interpolation** of the start and end joints over the T frames of the clip: the motion
  the infilling stage starts from. Reported as joints and, when a LiftUp stage is given, lifted to
  markers by *the same* LiftUp as the model's motion, so the marker columns compare like with like.
- **Ground truth** where a metric is meaningful on it: foot skating of the recorded motion (heel
  markers and foot joints) and contact / interpenetration of the recorded grasps. ADE and PSKL of
  the ground truth against itself are 0 by definition and are not reported.

Everything here is a pure function of tensors (and a stage module); the metrics themselves come
from :mod:`graspgen.metrics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from graspgen.geometry.interpolation import linear_interpolation

__all__ = ["MotionCandidate", "linear_baseline", "lifted", "ground_truth"]


@dataclass
class MotionCandidate:
    """One row of the motion table for one batch of clips.

    Attributes:
        joints: ``(B, K, T, 22, 3)`` K motions per clip (K = 1 for deterministic methods).
        markers: ``(B, K, T, 143, 3)`` or ``None`` (joints-only rows: no LiftUp given).
    """

    joints: Tensor
    markers: Tensor | None = None


def linear_baseline(start_joints: Tensor, end_joints: Tensor, num_frames: int) -> Tensor:
    """Straight-line joint motion between the start and end poses.

    Args:
        start_joints: ``(B, 22, 3)``; end_joints: ``(B, 22, 3)``.
        num_frames: T (61 for the paper's clips).

    Returns:
        ``(B, T, 22, 3)``, frame 0 = start and frame T−1 = end exactly.
    """
    if start_joints.shape != end_joints.shape or start_joints.dim() != 3:
        raise ValueError(
            f"start_joints {tuple(start_joints.shape)} and end_joints {tuple(end_joints.shape)} must both be (B, J, 3)"
        )
    return linear_interpolation(start_joints, end_joints, num_frames)


@torch.no_grad()
def lifted(liftup: nn.Module | None, joints: Tensor) -> Tensor | None:
    """Markers ``(..., T, 143, 3)`` of ``joints (..., T, 22, 3)`` by ``liftup.lift``; ``None`` without a LiftUp."""
    if liftup is None:
        return None
    lead = joints.shape[:-3]
    flat = joints.reshape(-1, *joints.shape[-3:])
    markers = liftup.lift(flat)
    return markers.reshape(*lead, *markers.shape[-3:])


def ground_truth(joints: Tensor, markers: Tensor | None) -> MotionCandidate:
    """The recorded clips as a candidate row: ``joints (B, T, 22, 3)``, ``markers (B, T, 143, 3)``."""
    return MotionCandidate(joints.unsqueeze(1), None if markers is None else markers.unsqueeze(1))
