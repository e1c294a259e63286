"""Pre-norm transformer blocks over token sequences ``(B, L, C)``."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from graspgen.nn.attention import (
    DistanceBiasedCrossAttention,
    MultiHeadCrossAttention,
    MultiHeadSelfAttention,
)

__all__ = [
    "FeedForward",
    "TransformerBlock",
    "TransformerEncoder",
    "CrossAttentionBlock",
    "DistanceBiasedCrossAttentionBlock",
    "LearnedQueryDecoder",
]


class FeedForward(nn.Module):
    """Token-wise MLP ``Linear(C, r·C) → GELU → Linear(r·C, C)`` on ``(..., C)``."""

    def __init__(self, dim: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        hidden = int(round(dim * mlp_ratio))
        self.net = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Dropout(dropout), nn.Linear(hidden, dim))

    def forward(self, x: Tensor) -> Tensor:
        """``(..., C)`` → ``(..., C)``."""
        return self.net(x)


class TransformerBlock(nn.Module):
    """Pre-norm block: ``x + SelfAttn(LN(x))`` then ``x + FFN(LN(x))`` on ``(B, L, C)``.

    Args:
        dim: token width ``C``.
        num_heads: attention heads.
        mlp_ratio: FFN hidden width / ``C``.
        dropout: dropout on attention probabilities and residual branches.
    """

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = MultiHeadSelfAttention(dim, num_heads, dropout=dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.ffn = FeedForward(dim, mlp_ratio, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, key_padding_mask: Tensor | None = None, attn_bias: Tensor | None = None) -> Tensor:
        """
        Args:
            x: ``(B, L, C)``.
            key_padding_mask: ``(B, L)`` bool, True = padding.
            attn_bias: additive logits broadcastable to ``(B, H, L, L)``.

        Returns:
            ``(B, L, C)``.
        """
        x = x + self.drop(self.attn(self.norm1(x), key_padding_mask, attn_bias))
        return x + self.drop(self.ffn(self.norm2(x)))


class TransformerEncoder(nn.Module):
    """A stack of :class:`TransformerBlock` followed by a final LayerNorm; ``(B, L, C)``."""

    def __init__(self, dim: int, depth: int, num_heads: int, mlp_ratio: float = 4.0, dropout: float = 0.0) -> None:
        super().__init__()
        self.layers = nn.ModuleList(TransformerBlock(dim, num_heads, mlp_ratio, dropout) for _ in range(depth))
        self.norm = nn.LayerNorm(dim)

    def forward(self, x: Tensor, key_padding_mask: Tensor | None = None) -> Tensor:
        """``(B, L, C)`` (+ optional ``(B, L)`` padding mask, True = padding) → ``(B, L, C)``."""
        for layer in self.layers:
            x = layer(x, key_padding_mask)
        return self.norm(x)


class CrossAttentionBlock(nn.Module):
    """Pre-norm decoder block on queries ``(B, Lq, C)`` given a context ``(B, Lk, C_ctx)``:
    optional query self-attention, then cross-attention to the context, then an FFN.

    Args:
        dim: query width ``C``.
        num_heads: heads.
        context_dim: context width (defaults to ``dim``).
        mlp_ratio: FFN hidden width / ``C``.
        dropout: dropout.
        self_attention: whether queries also attend to each other first.
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        context_dim: int | None = None,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        self_attention: bool = True,
    ) -> None:
        super().__init__()
        self.self_attn = MultiHeadSelfAttention(dim, num_heads, dropout) if self_attention else None
        self.norm_self = nn.LayerNorm(dim) if self_attention else None
        self.norm_query = nn.LayerNorm(dim)
        self.norm_context = nn.LayerNorm(dim if context_dim is None else context_dim)
        self.cross_attn = self._make_cross_attention(dim, num_heads, context_dim, dropout)
        self.norm_ffn = nn.LayerNorm(dim)
        self.ffn = FeedForward(dim, mlp_ratio, dropout)
        self.drop = nn.Dropout(dropout)

    def _make_cross_attention(self, dim, num_heads, context_dim, dropout) -> nn.Module:
        return MultiHeadCrossAttention(dim, num_heads, context_dim=context_dim, dropout=dropout)

    def _cross(self, query: Tensor, context: Tensor, key_padding_mask: Tensor | None, **kw) -> Tensor:
        return self.cross_attn(query, context, key_padding_mask=key_padding_mask)

    def forward(
        self,
        query: Tensor,
        context: Tensor,
        key_padding_mask: Tensor | None = None,
        query_padding_mask: Tensor | None = None,
        **kwargs,
    ) -> Tensor:
        """
        Args:
            query: ``(B, Lq, C)``.
            context: ``(B, Lk, C_ctx)``.
            key_padding_mask: ``(B, Lk)`` bool, True = padding context token.
            query_padding_mask: ``(B, Lq)`` bool for the query self-attention.

        Returns:
            ``(B, Lq, C)``.
        """
        if self.self_attn is not None:
            query = query + self.drop(self.self_attn(self.norm_self(query), query_padding_mask))
        context = self.norm_context(context)
        query = query + self.drop(self._cross(self.norm_query(query), context, key_padding_mask, **kwargs))
        return query + self.drop(self.ffn(self.norm_ffn(query)))


class DistanceBiasedCrossAttentionBlock(CrossAttentionBlock):
    """:class:`CrossAttentionBlock` whose cross-attention is
    :class:`~graspgen.nn.attention.DistanceBiasedCrossAttention` (logits ``−w·d``);
    ``forward(query, context, distances=(B, Lq, Lk), key_padding_mask=...)``.

    Args:
        distance_weight: initial ``w > 0``.
        learnable_weight: learn ``w`` (softplus-parametrised) or keep it fixed.
        (the others as :class:`CrossAttentionBlock`)
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        context_dim: int | None = None,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        self_attention: bool = True,
        distance_weight: float = 5.0,
        learnable_weight: bool = True,
    ) -> None:
        self._distance_weight = distance_weight
        self._learnable_weight = learnable_weight
        super().__init__(dim, num_heads, context_dim, mlp_ratio, dropout, self_attention)

    def _make_cross_attention(self, dim, num_heads, context_dim, dropout) -> nn.Module:
        return DistanceBiasedCrossAttention(
            dim,
            num_heads,
            context_dim=context_dim,
            distance_weight=self._distance_weight,
            learnable_weight=self._learnable_weight,
            dropout=dropout,
        )

    def _cross(self, query, context, key_padding_mask, distances: Tensor | None = None, **kw):
        if distances is None:
            raise ValueError("DistanceBiasedCrossAttentionBlock needs distances=(B, Lq, Lk)")
        return self.cross_attn(query, context, distances, key_padding_mask=key_padding_mask)


class LearnedQueryDecoder(nn.Module):
    """``num_queries`` learnable query tokens that cross-attend to a context.

    Used by LiftUp: 143 marker queries attend to the encoded joints of one frame.

    Args:
        num_queries: number of learnable queries ``Q``.
        dim: query width ``C``.
        depth: number of :class:`CrossAttentionBlock` layers.
        num_heads: heads.
        context_dim: context width (defaults to ``dim``).
        mlp_ratio: FFN ratio.
        dropout: dropout.
        self_attention: whether queries attend to each other in every layer.
    """

    def __init__(
        self,
        num_queries: int,
        dim: int,
        depth: int = 1,
        num_heads: int = 4,
        context_dim: int | None = None,
        mlp_ratio: float = 4.0,
        dropout: float = 0.0,
        self_attention: bool = True,
    ) -> None:
        super().__init__()
        self.queries = nn.Parameter(torch.nn.init.trunc_normal_(torch.empty(num_queries, dim), std=0.02))
        self.layers = nn.ModuleList(
            CrossAttentionBlock(dim, num_heads, context_dim, mlp_ratio, dropout, self_attention) for _ in range(depth)
        )
        self.norm = nn.LayerNorm(dim)

    def forward(self, context: Tensor, key_padding_mask: Tensor | None = None) -> Tensor:
        """``(B, Lk, C_ctx)`` (+ ``(B, Lk)`` padding mask) → ``(B, Q, C)``."""
        query = self.queries.unsqueeze(0).expand(context.shape[0], -1, -1)
        for layer in self.layers:
            query = layer(query, context, key_padding_mask)
        return self.norm(query)
