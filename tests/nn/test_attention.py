import math

import pytest
import torch

from graspgen.nn import (
    CrossAttentionBlock,
    DistanceBiasedCrossAttention,
    DistanceBiasedCrossAttentionBlock,
    LearnedQueryDecoder,
    MultiHeadCrossAttention,
    MultiHeadSelfAttention,
    TransformerBlock,
    TransformerEncoder,
)


def reference_attention(attn, query, context, bias=None, key_padding_mask=None):
    """Attention written out by hand (softmax of q·k/√d + bias), for comparison with SDPA."""
    b, lq, c = query.shape
    h, d = attn.num_heads, attn.head_dim
    q = attn.q_proj(query).view(b, lq, h, d).transpose(1, 2)
    k = attn.k_proj(context).view(b, -1, h, d).transpose(1, 2)
    v = attn.v_proj(context).view(b, -1, h, d).transpose(1, 2)
    logits = q @ k.transpose(-1, -2) / math.sqrt(d)
    if bias is not None:
        logits = logits + bias
    if key_padding_mask is not None:
        logits = logits.masked_fill(key_padding_mask[:, None, None, :], float("-inf"))
    out = torch.softmax(logits, -1) @ v
    return attn.out_proj(out.transpose(1, 2).reshape(b, lq, c))


def test_self_attention_matches_hand_written_softmax():
    attn = MultiHeadSelfAttention(16, 4)
    x = torch.randn(3, 7, 16)
    mask = torch.zeros(3, 7, dtype=torch.bool)
    mask[0, 5:] = True
    mask[2, 0] = True
    torch.testing.assert_close(attn(x, mask), reference_attention(attn, x, x, key_padding_mask=mask))


def test_masked_key_changes_nothing():
    attn = MultiHeadSelfAttention(16, 2)
    x = torch.randn(2, 6, 16)
    mask = torch.zeros(2, 6, dtype=torch.bool)
    mask[:, 4] = True
    out = attn(x, mask)
    x2 = x.clone()
    x2[:, 4] += 10 * torch.randn(2, 16)
    out2 = attn(x2, mask)
    # the masked token's own output (as a query) may change; every other token's may not
    keep = [0, 1, 2, 3, 5]
    torch.testing.assert_close(out[:, keep], out2[:, keep])
    assert not torch.allclose(attn(x2)[:, keep], attn(x)[:, keep])  # without the mask it would


def test_fully_padded_sample_gives_zero_attention_output_not_nan():
    attn = MultiHeadCrossAttention(8, 2)
    q, ctx = torch.randn(2, 3, 8), torch.randn(2, 5, 8)
    mask = torch.zeros(2, 5, dtype=torch.bool)
    mask[1] = True
    out = attn(q, ctx, key_padding_mask=mask)
    assert torch.isfinite(out).all()
    torch.testing.assert_close(out[1], attn.out_proj.bias.expand(3, 8))
    torch.testing.assert_close(out[0], attn(q[:1], ctx[:1])[0])


def test_bad_padding_mask_raises():
    attn = MultiHeadSelfAttention(8, 2)
    with pytest.raises(ValueError, match="key_padding_mask"):
        attn(torch.randn(2, 4, 8), torch.zeros(2, 4))  # not bool
    with pytest.raises(ValueError, match="divisible"):
        MultiHeadSelfAttention(10, 3)


def test_cross_attention_shapes_and_context_dim():
    attn = MultiHeadCrossAttention(16, 4, context_dim=24)
    assert attn(torch.randn(2, 143, 16), torch.randn(2, 22, 24)).shape == (2, 143, 16)


def test_distance_bias_is_minus_w_d():
    attn = DistanceBiasedCrossAttention(16, 4, distance_weight=5.0)
    torch.testing.assert_close(attn.distance_weight, torch.full((4,), 5.0))
    q, ctx = torch.randn(2, 4, 16), torch.randn(2, 9, 16)
    d = torch.rand(2, 4, 9)
    expected = reference_attention(attn, q, ctx, bias=-5.0 * d[:, None])
    torch.testing.assert_close(attn(q, ctx, d), expected)


def test_distance_weight_learnable_positive_or_fixed():
    learn = DistanceBiasedCrossAttention(8, 2, distance_weight=0.5)
    assert any(p is learn.raw_distance_weight for p in learn.parameters())
    with torch.no_grad():
        learn.raw_distance_weight.fill_(-20.0)
    assert (learn.distance_weight > 0).all()
    fixed = DistanceBiasedCrossAttention(8, 2, distance_weight=5.0, learnable_weight=False)
    assert all(p is not fixed.raw_distance_weight for p in fixed.parameters())
    assert "raw_distance_weight" in fixed.state_dict()
    with pytest.raises(ValueError, match="distance_weight"):
        DistanceBiasedCrossAttention(8, 2, distance_weight=0.0)


def test_large_distance_weight_attends_to_the_nearest_key():
    attn = DistanceBiasedCrossAttention(8, 2, distance_weight=1e4, learnable_weight=False)
    q, ctx = torch.randn(1, 3, 8), torch.randn(1, 6, 8)
    d = torch.rand(1, 3, 6) + 0.1
    nearest = d.argmin(-1)  # (1, 3)
    out = attn(q, ctx, d)
    v = attn.out_proj(attn.v_proj(ctx))  # output if all attention sits on one key
    torch.testing.assert_close(out[0], v[0, nearest[0]], atol=1e-4, rtol=1e-4)


def test_distance_shape_checked():
    attn = DistanceBiasedCrossAttention(8, 2)
    with pytest.raises(ValueError, match="distances"):
        attn(torch.randn(2, 3, 8), torch.randn(2, 5, 8), torch.rand(2, 5, 3))


def test_transformer_block_and_encoder_respect_masks_and_batch():
    block = TransformerBlock(16, 4)
    enc = TransformerEncoder(16, 2, 4)
    x = torch.randn(3, 5, 16)
    assert block(x).shape == (3, 5, 16) and enc(x).shape == (3, 5, 16)
    mask = torch.zeros(3, 5, dtype=torch.bool)
    mask[:, -1] = True
    x2 = x.clone()
    x2[:, -1] = torch.randn(3, 16)
    torch.testing.assert_close(enc(x, mask)[:, :-1], enc(x2, mask)[:, :-1])
    # nothing mixes samples: perturbing sample 0 leaves samples 1 and 2 unchanged
    x3 = x.clone()
    x3[0] += 1.0
    torch.testing.assert_close(enc(x3)[1:], enc(x)[1:])


def test_cross_attention_blocks_and_learned_queries():
    block = CrossAttentionBlock(16, 4, context_dim=8)
    q, ctx = torch.randn(2, 10, 16), torch.randn(2, 4, 8)
    assert block(q, ctx).shape == (2, 10, 16)
    dblock = DistanceBiasedCrossAttentionBlock(16, 4, context_dim=8, learnable_weight=False)
    assert dblock(q, ctx, distances=torch.rand(2, 10, 4)).shape == (2, 10, 16)
    with pytest.raises(ValueError, match="distances"):
        dblock(q, ctx)
    dec = LearnedQueryDecoder(143, 16, depth=2, num_heads=4, context_dim=8)
    out = dec(ctx)
    assert out.shape == (2, 143, 16)
    ctx2 = ctx.clone()
    ctx2[0] += torch.randn(4, 8)
    torch.testing.assert_close(dec(ctx2)[1], out[1])
    assert not torch.allclose(dec(ctx2)[0], out[0])


def test_attention_dropout_only_in_training():
    attn = MultiHeadSelfAttention(8, 2, dropout=0.5)
    x = torch.randn(2, 4, 8)
    attn.eval()
    torch.testing.assert_close(attn(x), attn(x))
    attn.train()
    assert not torch.allclose(attn(x), attn(x))
