import pytest
import torch

from graspgen.nn import (
    AxisAttention,
    AxisBlock,
    DualStreamBlock,
    SpatialAttention,
    SpatialBlock,
    TemporalAttention,
    TemporalBlock,
)


@pytest.fixture
def motion():
    return torch.randn(2, 6, 5, 16)  # (B, T, J, C)


@pytest.mark.parametrize("cls", [SpatialAttention, SpatialBlock])
def test_spatial_never_mixes_frames(cls, motion):
    layer = cls(16, 4)
    out = layer(motion)
    assert out.shape == motion.shape
    perturbed = motion.clone()
    perturbed[:, 2] += torch.randn(2, 5, 16)
    out2 = layer(perturbed)
    other = [0, 1, 3, 4, 5]
    torch.testing.assert_close(out2[:, other], out[:, other])
    # but it does mix the joints inside frame 2
    perturbed_joint = motion.clone()
    perturbed_joint[:, 2, 0] += torch.randn(2, 16)
    assert not torch.allclose(layer(perturbed_joint)[:, 2, 1:], out[:, 2, 1:])


@pytest.mark.parametrize("cls", [TemporalAttention, TemporalBlock])
def test_temporal_never_mixes_joints(cls, motion):
    layer = cls(16, 4)
    out = layer(motion)
    perturbed = motion.clone()
    perturbed[:, :, 3] += torch.randn(2, 6, 16)
    out2 = layer(perturbed)
    other = [0, 1, 2, 4]
    torch.testing.assert_close(out2[:, :, other], out[:, :, other])
    perturbed_frame = motion.clone()
    perturbed_frame[:, 0, 3] += torch.randn(2, 16)
    assert not torch.allclose(layer(perturbed_frame)[:, 1:, 3], out[:, 1:, 3])


def test_spatial_attention_equals_attention_per_frame(motion):
    layer = SpatialAttention(16, 4)
    per_frame = torch.stack([layer.attn(motion[:, t]) for t in range(motion.shape[1])], dim=1)
    torch.testing.assert_close(layer(motion), per_frame)


def test_temporal_attention_equals_attention_per_joint(motion):
    layer = TemporalAttention(16, 4)
    per_joint = torch.stack([layer.attn(motion[:, :, j]) for j in range(motion.shape[2])], dim=2)
    torch.testing.assert_close(layer(motion), per_joint)


def test_padding_masks(motion):
    layer = TemporalAttention(16, 4)
    mask = torch.zeros(2, 6, dtype=torch.bool)
    mask[:, 5] = True
    changed = motion.clone()
    changed[:, 5] = torch.randn(2, 5, 16)
    torch.testing.assert_close(layer(motion, mask)[:, :5], layer(changed, mask)[:, :5])
    spatial = SpatialAttention(16, 4)
    jmask = torch.zeros(2, 5, dtype=torch.bool)
    jmask[:, 0] = True
    changed = motion.clone()
    changed[:, :, 0] = torch.randn(2, 6, 16)
    torch.testing.assert_close(spatial(motion, jmask)[:, :, 1:], spatial(changed, jmask)[:, :, 1:])
    with pytest.raises(ValueError, match="frame_padding_mask"):
        layer(motion, torch.zeros(2, 5, dtype=torch.bool))
    with pytest.raises(ValueError, match=r"\(B, T, J, C\)"):
        layer(motion[0])


def test_dual_stream_block_starts_as_even_mix(motion):
    block = DualStreamBlock(16, 4)
    st = block.st_temporal(block.st_spatial(motion))
    ts = block.ts_spatial(block.ts_temporal(motion))
    torch.testing.assert_close(block.fusion_weights(st, ts), torch.full((2, 6, 5, 2), 0.5))
    torch.testing.assert_close(block(motion), 0.5 * st + 0.5 * ts)
    assert block.fusion.in_features == 32 and block.fusion.out_features == 2


def test_dual_stream_block_no_batch_mixing_and_learned_fusion(motion):
    block = DualStreamBlock(16, 4)
    with torch.no_grad():
        block.fusion.weight.normal_()
    out = block(motion)
    perturbed = motion.clone()
    perturbed[0] += 1.0
    torch.testing.assert_close(block(perturbed)[1], out[1])
    st = block.st_temporal(block.st_spatial(motion))
    ts = block.ts_spatial(block.ts_temporal(motion))
    alpha = block.fusion_weights(st, ts)
    torch.testing.assert_close(alpha.sum(-1), torch.ones(2, 6, 5))
    torch.testing.assert_close(out, alpha[..., :1] * st + alpha[..., 1:] * ts)


@pytest.mark.parametrize(
    ("axis", "named_attention", "named_block"),
    [("space", SpatialAttention, SpatialBlock), ("time", TemporalAttention, TemporalBlock)],
)
def test_axis_attention_is_the_spatial_and_temporal_attention(axis, named_attention, named_block, motion):
    for generic_cls, named_cls in ((AxisAttention, named_attention), (AxisBlock, named_block)):
        torch.manual_seed(0)
        generic = generic_cls(16, 4, axis)
        torch.manual_seed(0)
        named = named_cls(16, 4)
        assert generic.state_dict().keys() == named.state_dict().keys()
        torch.testing.assert_close(generic(motion), named(motion), rtol=0, atol=0)
    with pytest.raises(ValueError, match="axis"):
        AxisAttention(16, 4, "depth")


def test_factorised_block_state_dict_keys_are_stable():
    """Saved checkpoints name these keys (``layers.{i}.st_spatial.attn.attn.q_proj.weight``, ...)."""
    block_keys = [
        "norm1.weight",
        "norm1.bias",
        *(f"attn.attn.{p}_proj.{w}" for p in ("q", "k", "v", "out") for w in ("weight", "bias")),
        "norm2.weight",
        "norm2.bias",
        "ffn.net.0.weight",
        "ffn.net.0.bias",
        "ffn.net.3.weight",
        "ffn.net.3.bias",
    ]
    assert list(SpatialBlock(16, 4).state_dict()) == block_keys
    assert list(TemporalBlock(16, 4).state_dict()) == block_keys
    streams = ("st_spatial", "st_temporal", "ts_temporal", "ts_spatial")
    expected = [f"{s}.{k}" for s in streams for k in block_keys] + ["fusion.weight", "fusion.bias"]
    assert list(DualStreamBlock(16, 4).state_dict()) == expected
