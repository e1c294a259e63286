"""Factorised attention for motion tensors ``(B, T, J, C)`` and MotionBERT's dual-stream block.

Spatial attention runs over the ``J`` tokens of one frame, temporal attention over the ``T``
frames of one token — never over all ``T·J`` tokens at once (docs/conventions.md#reference-settings).
Both are one :class:`AxisAttention` with ``axis="space"`` or ``axis="time"``.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import Tensor, nn

from graspgen.nn.attention import MultiHeadSelfAttention
from graspgen.nn.transformer import FeedForward

__all__ = [
    "AxisAttention",
    "AxisBlock",
    "SpatialAttention",
    "TemporalAttention",
    "SpatialBlock",
    "TemporalBlock",
    "DualStreamBlock",
]

Axis = Literal["space", "time"]

# axis → (the dimension of (B, T, J, C) attended over, its padding mask's name, its letter)
_AXES: dict[str, tuple[int, str, str]] = {
    "space": (2, "token_padding_mask", "J"),
    "time": (1, "frame_padding_mask", "T"),
}


def _check_motion(x: Tensor) -> None:
    if x.dim() != 4:
        raise ValueError(f"expected a (B, T, J, C) tensor, got shape {tuple(x.shape)}")


class AxisAttention(nn.Module):
    """Self-attention along one axis of a motion tensor: ``(B, T, J, C)`` → ``(B, T, J, C)``.

    ``axis="space"`` attends over the ``J`` tokens of each frame (padding mask ``(B, J)``, the
    same for every frame); ``axis="time"`` over the ``T`` frames of each token (padding mask
    ``(B, T)``, the same for every token). The other axis is folded into the batch, so it is
    never mixed.

    Args:
        dim: ``C``.
        num_heads: heads.
        axis: ``"space"`` (over ``J``) or ``"time"`` (over ``T``).
        dropout: attention dropout.
    """

    def __init__(self, dim: int, num_heads: int, axis: Axis, dropout: float = 0.0) -> None:
        super().__init__()
        if axis not in _AXES:
            raise ValueError(f"axis must be 'space' or 'time', got {axis!r}")
        self.axis = axis
        self.attn = MultiHeadSelfAttention(dim, num_heads, dropout)

    def extra_repr(self) -> str:
        return f"axis={self.axis!r}"

    def forward(self, x: Tensor, padding_mask: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, T, J, C)``.
            padding_mask: bool, True = padding (ignored as a key): ``(B, J)`` tokens for
                ``axis="space"`` (``token_padding_mask``), ``(B, T)`` frames for ``axis="time"``
                (``frame_padding_mask``).

        Returns:
            ``(B, T, J, C)``.
        """
        _check_motion(x)
        dim, mask_name, letter = _AXES[self.axis]
        if dim == 1:
            x = x.transpose(1, 2)  # (B, J, T, C): attend over the last-but-one axis either way
        b, rows, length, c = x.shape
        mask = None
        if padding_mask is not None:
            if padding_mask.shape != (b, length):
                raise ValueError(
                    f"{mask_name} must be (B, {letter}) = ({b}, {length}), got {tuple(padding_mask.shape)}"
                )
            mask = padding_mask[:, None, :].expand(b, rows, length).reshape(b * rows, length)
        out = self.attn(x.reshape(b * rows, length, c), mask).view(b, rows, length, c)
        return out.transpose(1, 2) if dim == 1 else out


class SpatialAttention(AxisAttention):
    """:class:`AxisAttention` over the ``J`` tokens of each frame;
    ``forward(x (B, T, J, C), padding_mask (B, J) | None) → (B, T, J, C)`` (True = padding token)."""

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0) -> None:
        super().__init__(dim, num_heads, "space", dropout)


class TemporalAttention(AxisAttention):
    """:class:`AxisAttention` over the ``T`` frames of each token;
    ``forward(x (B, T, J, C), padding_mask (B, T) | None) → (B, T, J, C)`` (True = padding frame)."""

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0) -> None:
        super().__init__(dim, num_heads, "time", dropout)


class AxisBlock(nn.Module):
    """Pre-norm ``x + Attn(LN(x))``, ``x + FFN(LN(x))`` with an :class:`AxisAttention`;
    ``forward(x (B, T, J, C), padding_mask) → (B, T, J, C)``.

    Args:
        dim: ``C``.
        num_heads: heads.
        axis: ``"space"`` or ``"time"`` (see :class:`AxisAttention`).
        mlp_ratio: FFN ratio.
        dropout: dropout.
    """

    def __init__(self, dim: int, num_heads: int, axis: Axis, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = AxisAttention(dim, num_heads, axis, dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = FeedForward(dim, mlp_ratio, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, padding_mask: Tensor | None = None) -> Tensor:
        x = x + self.drop(self.attn(self.norm1(x), padding_mask))
        return x + self.drop(self.ffn(self.norm2(x)))


class SpatialBlock(AxisBlock):
    """:class:`AxisBlock` over the ``J`` tokens of each frame;
    ``forward(x (B, T, J, C), padding_mask (B, J) | None) → (B, T, J, C)`` (True = padding token)."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__(dim, num_heads, "space", mlp_ratio, dropout)


class TemporalBlock(AxisBlock):
    """:class:`AxisBlock` over the ``T`` frames of each token;
    ``forward(x (B, T, J, C), padding_mask (B, T) | None) → (B, T, J, C)`` (True = padding frame)."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__(dim, num_heads, "time", mlp_ratio, dropout)


class DualStreamBlock(nn.Module):
    """MotionBERT's DSTformer layer on ``(B, T, J, C)``.

    Two streams from the same input: spatial → temporal (``S→T``) and temporal → spatial
    (``T→S``). Per token they are fused as ``α₀·S→T + α₁·T→S`` with
    ``α = softmax(Linear(2C, 2)([S→T, T→S]))``; the fusion layer is zero-initialised so that
    it starts as an even mix (α = ½, ½).

    Args:
        dim: ``C``.
        num_heads: heads of every attention.
        mlp_ratio: FFN ratio.
        dropout: dropout.
    """

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        self.st_spatial = SpatialBlock(dim, num_heads, mlp_ratio, dropout)
        self.st_temporal = TemporalBlock(dim, num_heads, mlp_ratio, dropout)
        self.ts_temporal = TemporalBlock(dim, num_heads, mlp_ratio, dropout)
        self.ts_spatial = SpatialBlock(dim, num_heads, mlp_ratio, dropout)
        self.fusion = nn.Linear(2 * dim, 2)
        nn.init.zeros_(self.fusion.weight)
        nn.init.zeros_(self.fusion.bias)

    def fusion_weights(self, st: Tensor, ts: Tensor) -> Tensor:
        """``(B, T, J, 2)`` softmax weights of the two streams ``(B, T, J, C)`` each."""
        return torch.softmax(self.fusion(torch.cat([st, ts], dim=-1)), dim=-1)

    def forward(
        self,
        x: Tensor,
        frame_padding_mask: Tensor | None = None,
        token_padding_mask: Tensor | None = None,
    ) -> Tensor:
        """
        Args:
            x: ``(B, T, J, C)``.
            frame_padding_mask: ``(B, T)`` bool, True = padding frame.
            token_padding_mask: ``(B, J)`` bool, True = padding token.

        Returns:
            ``(B, T, J, C)``.
        """
        st = self.st_temporal(self.st_spatial(x, token_padding_mask), frame_padding_mask)
        ts = self.ts_spatial(self.ts_temporal(x, frame_padding_mask), token_padding_mask)
        alpha = self.fusion_weights(st, ts)
        return alpha[..., 0:1] * st + alpha[..., 1:2] * ts
