"""Interpolation of joint sequences."""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["linear_interpolation"]


def linear_interpolation(start: Tensor, end: Tensor, num_frames: int = 61) -> Tensor:
    """Per-point straight lines from ``start`` to ``end``, both ends included.

    Args:
        start: ``(B, N, 3)`` first frame.
        end: ``(B, N, 3)`` last frame.
        num_frames: T ≥ 2.

    Returns:
        ``(B, T, N, 3)`` with frame 0 = ``start`` and frame T−1 = ``end`` exactly.
    """
    if num_frames < 2:
        raise ValueError(f"num_frames must be >= 2, got {num_frames}")
    if start.shape != end.shape:
        raise ValueError(f"start {tuple(start.shape)} and end {tuple(end.shape)} must have the same shape")
    s = torch.linspace(0.0, 1.0, num_frames, dtype=start.dtype, device=start.device)
    s = s.view(1, num_frames, *([1] * (start.dim() - 1)))
    out = start.unsqueeze(1) * (1 - s) + end.unsqueeze(1) * s
    out[:, 0], out[:, -1] = start, end  # exact endpoints, no rounding
    return out
