"""Factorised attention for motion tensors ``(B, T, J, C)`` and MotionBERT's dual-stream block.

Spatial attention runs over the ``J`` tokens of one frame, temporal attention over the ``T``
frames of one token — never over all ``T·J`` tokens at once (docs/conventions.md#reference-settings).
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.nn.attention import MultiHeadSelfAttention
from graspgen.nn.transformer import FeedForward

__all__ = [
    "SpatialAttention",
    "TemporalAttention",
    "SpatialBlock",
    "TemporalBlock",
    "DualStreamBlock",
]


def _check_motion(x: Tensor) -> None:
    if x.dim() != 4:
        raise ValueError(f"expected a (B, T, J, C) tensor, got shape {tuple(x.shape)}")


class SpatialAttention(nn.Module):
    """Self-attention over the ``J`` tokens of each frame: ``(B, T, J, C)`` → ``(B, T, J, C)``.

    Args:
        dim: ``C``.
        num_heads: heads.
        dropout: attention dropout.
    """

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadSelfAttention(dim, num_heads, dropout)

    def forward(self, x: Tensor, token_padding_mask: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, T, J, C)``.
            token_padding_mask: ``(B, J)`` bool, True = that token is padding in every frame.

        Returns:
            ``(B, T, J, C)``.
        """
        _check_motion(x)
        b, t, j, c = x.shape
        mask = None
        if token_padding_mask is not None:
            if token_padding_mask.shape != (b, j):
                raise ValueError(
                    f"token_padding_mask must be (B, J) = ({b}, {j}), got {tuple(token_padding_mask.shape)}"
                )
            mask = token_padding_mask[:, None, :].expand(b, t, j).reshape(b * t, j)
        out = self.attn(x.reshape(b * t, j, c), mask)
        return out.view(b, t, j, c)


class TemporalAttention(nn.Module):
    """Self-attention over the ``T`` frames of each token: ``(B, T, J, C)`` → ``(B, T, J, C)``.

    Args:
        dim: ``C``.
        num_heads: heads.
        dropout: attention dropout.
    """

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.attn = MultiHeadSelfAttention(dim, num_heads, dropout)

    def forward(self, x: Tensor, frame_padding_mask: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, T, J, C)``.
            frame_padding_mask: ``(B, T)`` bool, True = padding frame (ignored as a key).

        Returns:
            ``(B, T, J, C)``.
        """
        _check_motion(x)
        b, t, j, c = x.shape
        mask = None
        if frame_padding_mask is not None:
            if frame_padding_mask.shape != (b, t):
                raise ValueError(
                    f"frame_padding_mask must be (B, T) = ({b}, {t}), got {tuple(frame_padding_mask.shape)}"
                )
            mask = frame_padding_mask[:, None, :].expand(b, j, t).reshape(b * j, t)
        seq = x.transpose(1, 2).reshape(b * j, t, c)
        out = self.attn(seq, mask)
        return out.view(b, j, t, c).transpose(1, 2)


class _FactorisedBlock(nn.Module):
    """Pre-norm ``x + Attn(LN(x))``, ``x + FFN(LN(x))`` with a factorised attention."""

    attention_cls: type[nn.Module]

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = self.attention_cls(dim, num_heads, dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = FeedForward(dim, mlp_ratio, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, padding_mask: Tensor | None = None) -> Tensor:
        x = x + self.drop(self.attn(self.norm1(x), padding_mask))
        return x + self.drop(self.ffn(self.norm2(x)))


class SpatialBlock(_FactorisedBlock):
    """Pre-norm transformer block with :class:`SpatialAttention`;
    ``forward(x (B, T, J, C), token_padding_mask (B, J) | None) → (B, T, J, C)``."""

    attention_cls = SpatialAttention


class TemporalBlock(_FactorisedBlock):
    """Pre-norm transformer block with :class:`TemporalAttention`;
    ``forward(x (B, T, J, C), frame_padding_mask (B, T) | None) → (B, T, J, C)``."""

    attention_cls = TemporalAttention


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
