import pytest
import torch

from graspgen.body.markers import BODY_PARTS, load_marker_set
from graspgen.nn import (
    BodyPartEmbedding,
    FrameEmbedding,
    JointEmbedding,
    LiftUpTransformer,
    MaskedMarkerTransformer,
    MaskToken,
    SpatioTemporalTransformer,
)


def test_body_part_embedding_follows_part_ids():
    ms = load_marker_set("f15_p22")
    emb = BodyPartEmbedding(ms.part_ids, 8)
    table = emb()
    assert table.shape == (143, 8) and emb.table.shape == (len(BODY_PARTS), 8)
    for n in (0, 64, 121, 142):
        torch.testing.assert_close(table[n], emb.table[ms.part_ids[n]])
    same = (ms.part_ids == ms.part_ids[70]).nonzero().flatten()
    torch.testing.assert_close(table[same], table[70].expand(len(same), 8))
    with pytest.raises(ValueError, match="part_ids"):
        BodyPartEmbedding(torch.tensor([0, 9]), 8)


def test_index_embeddings_and_mask_token():
    frames = FrameEmbedding(61, 4)
    assert frames(10).shape == (10, 4)
    torch.testing.assert_close(frames(10), frames()[:10])
    with pytest.raises(ValueError, match="frame embedding holds 61"):
        frames(62)
    assert JointEmbedding(23, 4)().shape == (23, 4)
    token = MaskToken(4)
    x = torch.randn(2, 5, 4)
    mask = torch.tensor([[True, False, False, False, True], [False] * 5])
    out = token(x, mask)
    torch.testing.assert_close(out[0, 0], token.token.detach())
    torch.testing.assert_close(out[0, 4], token.token.detach())
    torch.testing.assert_close(out[~mask], x[~mask])
    with pytest.raises(ValueError, match="bool"):
        token(x, mask.float())


def _changes_only(model_fn, x, perturb_index, unchanged_index):
    out = model_fn(x)
    x2 = x.clone()
    x2[perturb_index] += torch.randn_like(x2[perturb_index])
    torch.testing.assert_close(model_fn(x2)[unchanged_index], out[unchanged_index])


def test_masked_marker_transformer():
    model = MaskedMarkerTransformer(dim=16, depth=2, num_heads=2)
    x = torch.randn(3, 143, 3)
    assert model(x).shape == (3, 143, 3)
    _changes_only(model, x, 0, slice(1, None))  # no batch mixing
    mask = torch.zeros(3, 143, dtype=torch.bool)
    mask[:, [5, 70, 130]] = True
    # a masked marker's coordinates are never seen
    _changes_only(lambda m: model(m, mask), x, (slice(None), [5, 70, 130]), slice(None))
    assert MaskedMarkerTransformer("f0_p5", dim=8, depth=1, num_heads=2)(torch.randn(1, 79, 3)).shape == (1, 79, 3)
    with pytest.raises(ValueError, match=r"\(B, 143, 3\)"):
        model(torch.randn(2, 79, 3))


def test_spatio_temporal_transformer():
    model = SpatioTemporalTransformer(dim=16, depth=2, num_heads=2)
    x = torch.randn(2, 61, 23, 3)
    assert model(x).shape == (2, 61, 23, 3)
    _changes_only(model, x, 0, 1)
    frame_mask = torch.zeros(2, 61, dtype=torch.bool)
    frame_mask[:, 20:30] = True
    _changes_only(lambda c: model(c, frame_mask), x, (slice(None), slice(20, 30)), slice(None))
    # padding frames at the end are never attended to by the others
    pad = torch.zeros(2, 61, dtype=torch.bool)
    pad[:, 50:] = True
    _changes_only(
        lambda c: model(c, frame_padding_mask=pad), x, (slice(None), slice(50, None)), (slice(None), slice(0, 50))
    )
    assert model(x[:, :30]).shape == (2, 30, 23, 3)
    with pytest.raises(ValueError, match="at most 61"):
        model(torch.randn(1, 62, 23, 3))
    with pytest.raises(ValueError, match=r"\(B, T, 23, 3\)"):
        model(torch.randn(1, 61, 22, 3))
    residual = SpatioTemporalTransformer(dim=16, depth=1, num_heads=2, residual=True)
    torch.testing.assert_close(residual(x) - x, residual.head(residual.encode(residual.embed(x))))
    # with the residual, hidden frames get the interpolation of their visible neighbours as base
    from graspgen.geometry import fill_masked_frames

    head = residual.head(residual.encode(residual.embed(x, frame_mask)))
    torch.testing.assert_close(residual(x, frame_mask) - head, fill_masked_frames(x, frame_mask))
    token_mask = torch.zeros(2, 61, 23, dtype=torch.bool)
    token_mask[:, 10:15, 4] = True
    _changes_only(lambda c: residual(c, token_mask), x, (slice(None), slice(10, 15), 4), slice(None))


def test_liftup_transformer():
    model = LiftUpTransformer(dim=16, depth=2, num_heads=2, decoder_depth=1)
    joints = torch.randn(4, 22, 3)
    out = model(joints)
    assert out.shape == (4, 143, 3)
    _changes_only(model, joints, 0, slice(1, None))
    clips = torch.randn(2, 5, 22, 3)
    assert model(clips).shape == (2, 5, 143, 3)
    _changes_only(model, clips, (slice(None), 0), (slice(None), slice(1, None)))  # frames independent
    shift = torch.tensor([1.0, -2.0, 0.5])
    torch.testing.assert_close(model(joints + shift), out + shift, atol=1e-5, rtol=1e-5)
    with pytest.raises(ValueError, match="joints"):
        model(torch.randn(4, 21, 3))
