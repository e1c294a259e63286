"""LiftUp: shapes, world-frame equivariance, determinism, right-hand weighting, overfitting."""

from __future__ import annotations

import math

import pytest
import torch

from graspgen.body.markers import load_marker_set
from graspgen.geometry.frames import FloorTransform
from tests.stages.conftest import standing_joints, tiny_liftup


def _motion(b: int = 2, t: int = 5) -> torch.Tensor:
    start = standing_joints(b)
    drift = torch.linspace(0, 0.3, t)[None, :, None, None] * torch.tensor([1.0, 0.5, 0.0])
    return start[:, None] + drift


def test_lift_shapes_and_frame_by_frame():
    model = tiny_liftup().eval()
    joints = _motion()
    with torch.no_grad():
        markers = model.lift(joints)
        single = model.lift(joints[:, 2])
    assert markers.shape == (2, 5, 143, 3)
    assert single.shape == (2, 143, 3)
    torch.testing.assert_close(markers[:, 2], single, atol=1e-5, rtol=0)  # frames are independent


def test_lift_follows_world_yaw_and_translation():
    """lift(R·j + t) = R·lift(j) + t for any yaw R about z and floor translation t."""
    model = tiny_liftup().eval()
    joints = _motion()
    moved = FloorTransform.from_yaw_translation(
        torch.tensor([0.7, -2.1]), torch.tensor([[1.0, -3.0, 0.0], [0.2, 0.4, 0.0]])
    )
    with torch.no_grad():
        expected = moved.invert(model.lift(joints))
        got = model.lift(moved.invert(joints))
    torch.testing.assert_close(got, expected, atol=2e-5, rtol=0)


def test_lift_is_deterministic():
    model = tiny_liftup().eval()
    joints = _motion()
    with torch.no_grad():
        assert torch.equal(model.lift(joints), model.lift(joints))


def test_lift_rejects_bad_shapes():
    with pytest.raises(ValueError, match="22, 3"):
        tiny_liftup().lift(torch.zeros(2, 5, 21, 3))


def test_right_hand_markers_weigh_twice():
    model = tiny_liftup()
    rh = load_marker_set("f15_p22").right_hand
    assert torch.equal(model.right_hand, rh.sort().values)
    assert torch.all(model.marker_weights[rh] == 2.0)
    assert float(model.marker_weights.sum()) == 143 + 37
    # an error on a right-hand marker costs twice an error on a body marker
    target = torch.zeros(1, 143, 3)
    a, b = target.clone(), target.clone()
    a[0, 70, 0] = 1.0  # right finger
    b[0, 3, 0] = 1.0  # body
    assert float(model.point_loss(a, target, model.marker_weights)) == pytest.approx(
        2 * float(model.point_loss(b, target, model.marker_weights))
    )
    # the paper's L1 by default: twice the error costs twice (the MSE option: four times)
    assert model.hparams.loss == "l1"
    target2 = torch.zeros(1, 143, 3)
    c = target2.clone()
    c[0, 3, 0] = 2.0
    assert float(model.point_loss(c, target2, model.marker_weights)) == pytest.approx(
        2 * float(model.point_loss(b, target, model.marker_weights))
    )
    mse = tiny_liftup(loss="mse")
    assert float(mse.point_loss(c, target2, mse.marker_weights)) == pytest.approx(
        4 * float(mse.point_loss(b, target, mse.marker_weights))
    )
    with pytest.raises(ValueError, match="loss must be one of"):
        tiny_liftup(loss="huber")


def test_overfits_one_batch():
    torch.manual_seed(0)
    model = tiny_liftup(dim=32)
    g = torch.Generator().manual_seed(0)
    joints = torch.randn(4, 22, 3, generator=g) * 0.3
    markers = torch.randn(4, 143, 3, generator=g) * 0.05 + joints[:, torch.arange(143) % 22]
    batch = {"joints": joints, "markers": markers}
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = float(model.compute_losses(batch)["loss"].detach())
    for _ in range(200):
        loss = model.compute_losses(batch)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    last = float(model.compute_losses(batch)["loss"].detach())
    print(f"LiftUp overfit: {first:.5f} -> {last:.5f}")
    assert last < 0.1 * first
    assert not math.isnan(last)
