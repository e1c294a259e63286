"""TemporalInfilling: shapes, exact endpoints, world-frame equivariance, determinism, overfitting."""

from __future__ import annotations

import pytest
import torch

from graspgen.geometry.frames import FloorTransform, canonicalize_motion, to_pelvis_tokens
from graspgen.geometry.interpolation import linear_interpolation
from tests.stages.conftest import standing_joints, tiny_infilling


def _perturbed(model):
    """Give a zero-initialised output layer some weights so the model is not the identity."""
    with torch.no_grad():
        torch.nn.init.normal_(model.backbone.head.weight, std=0.3)
        torch.nn.init.normal_(model.backbone.head.bias, std=0.1)
    return model.eval()


def test_untrained_model_is_the_linear_interpolation():
    model = tiny_infilling().eval()
    start, end = standing_joints(3, seed=1), standing_joints(3, seed=2)
    with torch.no_grad():
        motion = model.infill(start, end)
    assert motion.shape == (3, 61, 22, 3)
    torch.testing.assert_close(motion, linear_interpolation(start, end, 61), atol=1e-5, rtol=0)


def test_infill_shapes_and_exact_endpoints():
    model = _perturbed(tiny_infilling())
    start, end = standing_joints(2, seed=3), standing_joints(2, seed=4)
    with torch.no_grad():
        motion = model.infill(start, end)
    assert motion.shape == (2, 61, 22, 3)
    assert torch.equal(motion[:, 0], start) and torch.equal(motion[:, -1], end)
    # the inner frames are refined, not the interpolation
    assert (motion - linear_interpolation(start, end, 61)).abs().max() > 1e-3


def test_infill_follows_world_yaw_and_translation():
    model = _perturbed(tiny_infilling())
    start, end = standing_joints(2, seed=5), standing_joints(2, seed=6)
    moved = FloorTransform.from_yaw_translation(
        torch.tensor([1.1, -0.4]), torch.tensor([[3.0, 1.0, 0.0], [-1.0, 2.0, 0.0]])
    )
    with torch.no_grad():
        expected = moved.invert(model.infill(start, end))
        got = model.infill(moved.invert(start), moved.invert(end))
    torch.testing.assert_close(got, expected, atol=5e-5, rtol=0)


def test_infill_is_deterministic_and_batch_independent():
    model = _perturbed(tiny_infilling())
    start, end = standing_joints(3, seed=7), standing_joints(3, seed=8)
    with torch.no_grad():
        a = model.infill(start, end)
        b = model.infill(start, end)
        alone = model.infill(start[1:2], end[1:2])
    assert torch.equal(a, b)
    torch.testing.assert_close(a[1:2], alone, atol=1e-5, rtol=0)


def test_infill_rejects_bad_shapes():
    with pytest.raises(ValueError, match="start_joints"):
        tiny_infilling().infill(torch.zeros(2, 22, 3), torch.zeros(3, 22, 3))


def test_forward_pins_the_end_frames():
    model = _perturbed(tiny_infilling())
    tokens = torch.randn(2, 61, 23, 3)
    out = model(tokens)
    assert torch.equal(out[:, 0], tokens[:, 0]) and torch.equal(out[:, -1], tokens[:, -1])


def _clip_batch(b: int = 4):
    """Canonical clips whose inner frames bend away from the straight line (an arc)."""
    start, end = standing_joints(b, seed=10), standing_joints(b, seed=11)
    line = linear_interpolation(start, end, 61)
    s = torch.linspace(0, 1, 61)[None, :, None, None]
    arc = line + torch.sin(torch.pi * s) * torch.tensor([0.3, 0.0, 0.1])
    joints, _ = canonicalize_motion(arc)
    contact = torch.zeros(b, 61, 4, dtype=torch.bool)
    contact[:, :20] = True
    return {
        "joints": joints,
        "tokens": to_pelvis_tokens(joints),
        "foot_contact": contact,
        "start_joints": joints[:, 0],
        "end_joints": joints[:, -1],
    }


def test_loss_terms_are_logged_and_finite():
    terms = tiny_infilling().compute_losses(_clip_batch())
    for name in ("loss", "recon", "vel", "accel", "pelvis", "foot"):
        assert torch.isfinite(terms[name]), name
    assert terms["foot"] > 0  # the arc moves the feet on contact frames


def test_overfits_one_batch():
    torch.manual_seed(0)
    model = tiny_infilling(dim=32)
    batch = _clip_batch()
    batch["foot_contact"][:] = False  # the arc's feet slide: a contact term could not reach 0
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = float(model.compute_losses(batch)["loss"].detach())
    for _ in range(80):
        loss = model.compute_losses(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    last = float(model.compute_losses(batch)["loss"].detach())
    print(f"TemporalInfilling overfit: {first:.5f} -> {last:.5f}")
    assert last < 0.1 * first
