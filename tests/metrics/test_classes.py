"""torchmetrics classes: accumulating over batches equals the functional form on all data."""

from __future__ import annotations

import math

import pytest
import torch

from graspgen.metrics import ADE, APD, PSKL, ContactRatio, FootSkating, MinADE, PenetrationDepth
from graspgen.metrics import functional as F


def sphere_sdf(points: torch.Tensor) -> torch.Tensor:
    return points.norm(dim=-1) - 0.05


def batches(x: torch.Tensor, sizes=(2, 3, 1)):
    out, start = [], 0
    for s in sizes:
        out.append(x[start : start + s])
        start += s
    return out


def test_batched_updates_equal_functional():
    torch.manual_seed(0)
    samples = torch.randn(6, 4, 5, 3)
    pred, target = torch.randn(6, 9, 5, 3), torch.randn(6, 9, 5, 3)
    multi = torch.randn(6, 3, 9, 5, 3)
    feet = torch.randn(6, 9, 2, 3) * 0.05
    points = torch.randn(6, 30, 3) * 0.05
    joints_p = torch.randn(6, 9, 4, 3).cumsum(1)
    joints_t = torch.randn(6, 9, 4, 3).cumsum(1)

    apd, ade, made, skate = APD(), ADE(), MinADE(), FootSkating()
    contact, pen, pskl = ContactRatio(), PenetrationDepth(), PSKL(num_frames=9, num_joints=4)
    for s, p, t, m, f, pt, jp, jt in zip(
        *(batches(x) for x in (samples, pred, target, multi, feet, points, joints_p, joints_t)),
        strict=True,
    ):
        apd.update(s)
        ade.update(p, t)
        made.update(m, t)
        skate.update(f)
        contact.update(pt, sphere_sdf)
        pen.update(pt, sphere_sdf)
        pskl.update(jp, jt)

    close = dict(rel=1e-12, abs=1e-15)
    assert float(apd.compute()) == pytest.approx(float(F.apd(samples)), **close)
    assert float(ade.compute()) == pytest.approx(float(F.ade(pred, target)), **close)
    assert float(made.compute()) == pytest.approx(float(F.min_ade(multi, target)), **close)
    assert float(skate.compute()) == pytest.approx(float(F.foot_skating(feet)), **close)
    assert float(contact.compute()) == pytest.approx(float(F.contact_ratio(points, sphere_sdf)), **close)
    depths = pen.compute()
    assert float(depths["depth"]) == pytest.approx(float(F.penetration_depth(points, sphere_sdf)), **close)
    assert float(depths["mean_depth"]) == pytest.approx(float(F.mean_penetration_depth(points, sphere_sdf)), **close)
    assert float(depths["max_depth"]) == pytest.approx(float(F.max_penetration_depth(points, sphere_sdf)), **close)
    ours, ref = pskl.compute(), F.pskl(joints_p, joints_t)
    assert float(ours[0]) == pytest.approx(float(ref[0]), rel=1e-9)
    assert float(ours[1]) == pytest.approx(float(ref[1]), rel=1e-9)


def test_reset_and_state_reduction_are_sums():
    metric = ADE()
    metric.update(torch.zeros(1, 2, 3, 3), torch.ones(1, 2, 3, 3))
    assert float(metric.compute()) == pytest.approx(math.sqrt(3))
    metric.reset()
    metric.update(torch.zeros(1, 2, 3, 3), torch.zeros(1, 2, 3, 3))
    assert float(metric.compute()) == 0.0
    for m in (APD(), ADE(), MinADE(), PSKL(), FootSkating(), ContactRatio(), PenetrationDepth()):
        assert m._reductions and all(
            fx is torch.sum or getattr(fx, "__name__", "") == "dim_zero_sum" for fx in m._reductions.values()
        ), type(m).__name__


def test_pskl_checks_its_configured_shape():
    metric = PSKL(num_frames=61, num_joints=22)
    with pytest.raises(ValueError, match=r"built for \(B, 61, 22, 3\)"):
        metric.update(torch.zeros(1, 30, 22, 3), torch.zeros(1, 30, 22, 3))
    with pytest.raises(ValueError, match="num_frames > order"):
        PSKL(num_frames=2, order=2)


def test_pskl_positions_and_velocities_are_selectable():
    x = torch.randn(2, 12, 3, 3, dtype=torch.float64).cumsum(1)
    y = torch.randn(2, 12, 3, 3, dtype=torch.float64).cumsum(1)
    for order in (0, 1):
        metric = PSKL(num_frames=12, num_joints=3, order=order)
        metric.update(x, y)
        torch.testing.assert_close(torch.stack(metric.compute()), torch.stack(F.pskl(x, y, order=order)))
