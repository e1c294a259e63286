"""Interpolation of joint sequences."""

from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["linear_interpolation", "fill_masked_frames"]


def linear_interpolation(start: Tensor, end: Tensor, num_frames: int = 61) -> Tensor:
    """Per-point straight lines from ``start`` to ``end``, both ends included.

    Args:
        start: ``(B, N, 3)`` first frame.
        end: ``(B, N, 3)`` last frame.
        num_frames: T ≥ 2.

    Returns:
        ``(B, T, N, 3)`` with frame 0 = ``start`` and frame T−1 = ``end`` exactly.

    >>> import torch
    >>> path = linear_interpolation(torch.zeros(1, 1, 3), torch.ones(1, 1, 3), num_frames=5)
    >>> path.shape, path[0, :, 0, 0]
    (torch.Size([1, 5, 1, 3]), tensor([0.0000, 0.2500, 0.5000, 0.7500, 1.0000]))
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


def fill_masked_frames(clips: Tensor, mask: Tensor) -> Tensor:
    """Replace hidden frames by the linear interpolation of the nearest visible frames.

    A hidden frame between visible frames ``a < t < b`` becomes
    ``x_a + (t − a)/(b − a)·(x_b − x_a)``; hidden frames before the first (after the last)
    visible frame copy it. This turns frame masking into the infilling input a
    :class:`~graspgen.stages.TemporalInfilling` refines.

    Args:
        clips: ``(B, T, ...)``.
        mask: ``(B, T)`` bool, True = hidden. A clip with no visible frame is returned as is.

    Returns:
        ``(B, T, ...)``; visible frames unchanged.

    Frames 1 and 2 lie between the visible frames 0 and 3; frame 4, after the last visible
    frame, copies it:

    >>> import torch
    >>> clips = torch.tensor([[0.0, 9.0, 9.0, 3.0, 9.0]])[..., None]  # (B, T, 1)
    >>> mask = torch.tensor([[False, True, True, False, True]])
    >>> fill_masked_frames(clips, mask)[..., 0]
    tensor([[0., 1., 2., 3., 3.]])
    """
    if mask.shape != clips.shape[:2] or mask.dtype != torch.bool:
        raise ValueError(
            f"mask must be a bool (B, T) = {tuple(clips.shape[:2])} tensor, got {mask.dtype} {tuple(mask.shape)}"
        )
    b, t = mask.shape
    frames = torch.arange(t, device=clips.device).expand(b, t)
    visible = ~mask
    prev = torch.where(visible, frames, torch.full_like(frames, -1)).cummax(dim=1).values
    after = torch.where(visible, frames, torch.full_like(frames, t)).flip(1).cummin(dim=1).values.flip(1)
    prev_ok, after_ok = prev >= 0, after < t
    lo = torch.where(prev_ok, prev, after).clamp(0, t - 1)
    hi = torch.where(after_ok, after, prev).clamp(0, t - 1)
    span = (hi - lo).clamp(min=1).to(clips.dtype)
    weight = ((frames - lo).to(clips.dtype) / span).clamp(0, 1)
    weight = torch.where(prev_ok & after_ok, weight, torch.zeros_like(weight))
    view = (b, t) + (1,) * (clips.dim() - 2)
    index = lambda i: i.view(view).expand_as(clips)  # noqa: E731
    start, end = clips.gather(1, index(lo)), clips.gather(1, index(hi))
    filled = start + weight.view(view) * (end - start)
    keep = (visible | ~(prev_ok | after_ok)).view(view)
    return torch.where(keep, clips, filled)
