"""Learned embeddings (body part, marker, joint, frame) and a learnable mask token."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.body.markers import BODY_PARTS

__all__ = [
    "BodyPartEmbedding",
    "IndexEmbedding",
    "JointEmbedding",
    "MarkerEmbedding",
    "FrameEmbedding",
    "MaskToken",
]


def _trunc_normal(*shape: int) -> Tensor:
    return nn.init.trunc_normal_(torch.empty(*shape), std=0.02)


class BodyPartEmbedding(nn.Module):
    """One learned vector per body part (the 9 :data:`~graspgen.body.markers.BODY_PARTS`),
    looked up for every marker through ``part_ids``.

    Args:
        part_ids: ``(N,)`` part index of each marker (``MarkerSet.part_ids``), stored as a buffer.
        dim: embedding width ``C``.
        num_parts: number of parts (9).
    """

    def __init__(self, part_ids: Tensor, dim: int, num_parts: int = len(BODY_PARTS)) -> None:
        super().__init__()
        part_ids = torch.as_tensor(part_ids, dtype=torch.long)
        if part_ids.dim() != 1 or part_ids.min() < 0 or part_ids.max() >= num_parts:
            raise ValueError(f"part_ids must be (N,) with values in [0, {num_parts}), got {part_ids}")
        self.register_buffer("part_ids", part_ids, persistent=False)
        self.table = nn.Parameter(_trunc_normal(num_parts, dim))

    def forward(self) -> Tensor:
        """``(N, C)``: the part embedding of every marker."""
        return self.table[self.part_ids]


class IndexEmbedding(nn.Module):
    """A learned vector per position ``0..count-1``; ``forward(n)`` → the first ``n`` rows
    ``(n, C)`` (``n`` defaults to ``count``)."""

    kind = "index"

    def __init__(self, count: int, dim: int) -> None:
        super().__init__()
        self.count = count
        self.table = nn.Parameter(_trunc_normal(count, dim))

    def forward(self, n: int | None = None) -> Tensor:
        n = self.count if n is None else n
        if n > self.count:
            raise ValueError(f"{self.kind} embedding holds {self.count} positions, asked for {n}")
        return self.table[:n]


class JointEmbedding(IndexEmbedding):
    """Learned embedding per joint (or pelvis-layout token); ``forward(J)`` → ``(J, C)``."""

    kind = "joint"


class MarkerEmbedding(IndexEmbedding):
    """Learned embedding per marker; ``forward(N)`` → ``(N, C)``. The part embedding alone
    cannot tell apart the markers of one part, which a masked marker needs."""

    kind = "marker"


class FrameEmbedding(IndexEmbedding):
    """Learned embedding per frame (``count`` = max frames, 61); ``forward(T)`` → ``(T, C)``."""

    kind = "frame"


class MaskToken(nn.Module):
    """A learnable token that replaces the embeddings of masked (hidden) positions.

    The reference implementation zeroed the input coordinates instead, which a model cannot
    tell apart from a real point at the origin.
    """

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.token = nn.Parameter(_trunc_normal(dim))

    def forward(self, x: Tensor, mask: Tensor | None) -> Tensor:
        """
        Args:
            x: ``(..., C)`` embedded tokens.
            mask: bool broadcastable to ``x.shape[:-1]``, True = replace by the mask token.

        Returns:
            ``(..., C)``.
        """
        if mask is None:
            return x
        if mask.dtype != torch.bool:
            raise ValueError(f"mask must be bool, got {mask.dtype}")
        return torch.where(mask.unsqueeze(-1), self.token.to(x.dtype), x)
