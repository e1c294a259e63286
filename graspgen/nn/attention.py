"""Multi-head attention on :func:`torch.nn.functional.scaled_dot_product_attention`.

Mask convention (the same as :class:`torch.nn.MultiheadAttention`): a ``key_padding_mask`` is a
bool tensor ``(B, L)`` that is **True where a key is padding** and must be ignored. A query whose
keys are all padding gets a zero attention output (instead of NaN).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = [
    "MultiHeadAttention",
    "MultiHeadSelfAttention",
    "MultiHeadCrossAttention",
    "DistanceBiasedCrossAttention",
    "build_attention_bias",
]


def _check_padding_mask(mask: Tensor | None, batch: int, length: int, name: str) -> None:
    if mask is None:
        return
    if mask.dtype != torch.bool or mask.shape != (batch, length):
        raise ValueError(
            f"{name} must be a bool tensor of shape (B, L) = ({batch}, {length}), True = padding; "
            f"got dtype {mask.dtype} and shape {tuple(mask.shape)}"
        )


def build_attention_bias(
    key_padding_mask: Tensor | None,
    bias: Tensor | None,
    num_queries: int,
    dtype: torch.dtype,
) -> tuple[Tensor | None, Tensor | None]:
    """Combine a key-padding mask and an additive logit bias into one SDPA float mask.

    Args:
        key_padding_mask: ``(B, Lk)`` bool, True = padding, or None.
        bias: additive logits broadcastable to ``(B, H, Lq, Lk)``, or None.
        num_queries: ``Lq``.
        dtype: float dtype of the attention inputs.

    Returns:
        ``(attn_mask, empty_rows)``: a float mask broadcastable to ``(B, H, Lq, Lk)`` (or None)
        and a ``(B, 1, 1, 1)`` bool tensor marking samples whose keys are all padding (or None).
    """
    if key_padding_mask is None:
        return (None if bias is None else bias.to(dtype)), None
    pad = key_padding_mask[:, None, None, :]  # (B, 1, 1, Lk)
    empty = pad.all(dim=-1, keepdim=True)  # (B, 1, 1, 1)
    # A fully padded row would softmax over -inf only (NaN): unmask it and zero its output later.
    pad = pad & ~empty
    mask = torch.zeros(pad.shape, dtype=dtype, device=pad.device).masked_fill(pad, float("-inf"))
    if bias is not None:
        mask = mask + bias.to(dtype)
    if mask.shape[-2] != num_queries:
        mask = mask.expand(*mask.shape[:-2], num_queries, mask.shape[-1])
    return mask, empty


class MultiHeadAttention(nn.Module):
    """Multi-head attention from queries ``(B, Lq, C)`` to a context ``(B, Lk, C_ctx)``.

    Args:
        dim: query and output width ``C``.
        num_heads: heads; ``dim`` must be divisible by it.
        context_dim: context width (defaults to ``dim``).
        dropout: attention-probability dropout (training only).
        bias: whether the projections have biases.
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        context_dim: int | None = None,
        dropout: float = 0.0,
        bias: bool = True,
    ) -> None:
        super().__init__()
        if dim % num_heads != 0:
            raise ValueError(f"dim ({dim}) must be divisible by num_heads ({num_heads})")
        context_dim = dim if context_dim is None else context_dim
        self.dim = dim
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.dropout = dropout
        self.q_proj = nn.Linear(dim, dim, bias=bias)
        self.k_proj = nn.Linear(context_dim, dim, bias=bias)
        self.v_proj = nn.Linear(context_dim, dim, bias=bias)
        self.out_proj = nn.Linear(dim, dim, bias=bias)

    def _heads(self, x: Tensor) -> Tensor:
        batch, length, _ = x.shape
        return x.view(batch, length, self.num_heads, self.head_dim).transpose(1, 2)

    def forward(
        self,
        query: Tensor,
        context: Tensor,
        key_padding_mask: Tensor | None = None,
        attn_bias: Tensor | None = None,
    ) -> Tensor:
        """
        Args:
            query: ``(B, Lq, C)``.
            context: ``(B, Lk, C_ctx)``.
            key_padding_mask: ``(B, Lk)`` bool, True = ignore that key.
            attn_bias: additive logits broadcastable to ``(B, H, Lq, Lk)``.

        Returns:
            ``(B, Lq, C)``.
        """
        if query.dim() != 3 or context.dim() != 3 or query.shape[0] != context.shape[0]:
            raise ValueError(
                f"expected query (B, Lq, C) and context (B, Lk, C_ctx), got {tuple(query.shape)} "
                f"and {tuple(context.shape)}"
            )
        batch, num_queries, _ = query.shape
        _check_padding_mask(key_padding_mask, batch, context.shape[1], "key_padding_mask")
        q = self._heads(self.q_proj(query))
        k = self._heads(self.k_proj(context))
        v = self._heads(self.v_proj(context))
        mask, empty = build_attention_bias(key_padding_mask, attn_bias, num_queries, q.dtype)
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0)
        if empty is not None:
            out = out.masked_fill(empty, 0.0)
        out = out.transpose(1, 2).reshape(batch, num_queries, self.dim)
        return self.out_proj(out)


class MultiHeadSelfAttention(MultiHeadAttention):
    """Self-attention over a token sequence ``(B, L, C)`` → ``(B, L, C)``."""

    def __init__(self, dim: int, num_heads: int, dropout: float = 0.0, bias: bool = True) -> None:
        super().__init__(dim, num_heads, context_dim=dim, dropout=dropout, bias=bias)

    def forward(  # type: ignore[override]
        self,
        x: Tensor,
        key_padding_mask: Tensor | None = None,
        attn_bias: Tensor | None = None,
    ) -> Tensor:
        """
        Args:
            x: ``(B, L, C)``.
            key_padding_mask: ``(B, L)`` bool, True = padding (ignored as a key).
            attn_bias: additive logits broadcastable to ``(B, H, L, L)``.

        Returns:
            ``(B, L, C)``.
        """
        return super().forward(x, x, key_padding_mask=key_padding_mask, attn_bias=attn_bias)


class MultiHeadCrossAttention(MultiHeadAttention):
    """Cross-attention from queries ``(B, Lq, C)`` to a context ``(B, Lk, C_ctx)`` (LiftUp)."""


def _inverse_softplus(value: float) -> float:
    return value + math.log(-math.expm1(-value))


class DistanceBiasedCrossAttention(MultiHeadAttention):
    """Cross-attention whose logits get the bias ``−w·d`` (the paper's ``I_w(d) = exp(−w·d)``).

    Queries (e.g. marker tokens) attend to context tokens (e.g. object points); ``d[b, q, k]``
    is the distance between query ``q`` and key ``k``, so near keys get more attention. The bias
    is ``log I_w(d) = −w·d`` added to the scaled dot-product logits.

    Args:
        dim: query width ``C``.
        num_heads: heads.
        context_dim: context width (defaults to ``dim``).
        distance_weight: initial ``w > 0`` (the reference code used 5).
        learnable_weight: learn ``w`` (one per head, ``w = softplus(raw)`` so it stays > 0);
            otherwise ``w`` is a fixed buffer.
        dropout: attention dropout.
    """

    def __init__(
        self,
        dim: int,
        num_heads: int,
        context_dim: int | None = None,
        distance_weight: float = 5.0,
        learnable_weight: bool = True,
        dropout: float = 0.0,
    ) -> None:
        super().__init__(dim, num_heads, context_dim=context_dim, dropout=dropout)
        if distance_weight <= 0:
            raise ValueError(f"distance_weight must be > 0, got {distance_weight}")
        raw = torch.full((num_heads,), _inverse_softplus(float(distance_weight)))
        if learnable_weight:
            self.raw_distance_weight = nn.Parameter(raw)
        else:
            self.register_buffer("raw_distance_weight", raw)

    @property
    def distance_weight(self) -> Tensor:
        """``(H,)`` the current ``w > 0`` of each head."""
        return F.softplus(self.raw_distance_weight)

    def forward(  # type: ignore[override]
        self,
        query: Tensor,
        context: Tensor,
        distances: Tensor,
        key_padding_mask: Tensor | None = None,
    ) -> Tensor:
        """
        Args:
            query: ``(B, Lq, C)``.
            context: ``(B, Lk, C_ctx)``.
            distances: ``(B, Lq, Lk)`` non-negative query-to-key distances (metres).
            key_padding_mask: ``(B, Lk)`` bool, True = padding.

        Returns:
            ``(B, Lq, C)``.
        """
        expected = (query.shape[0], query.shape[1], context.shape[1])
        if distances.shape != expected:
            raise ValueError(f"distances must have shape (B, Lq, Lk) = {expected}, got {tuple(distances.shape)}")
        weight = self.distance_weight.to(distances.dtype)
        bias = -weight[None, :, None, None] * distances[:, None]  # (B, H, Lq, Lk)
        return super().forward(query, context, key_padding_mask=key_padding_mask, attn_bias=bias)
