"""Heel contact, heel speed and steps (the stride measure), and the plausibility checks that see
sliding feet and a hand inside the object."""

from __future__ import annotations

import pytest
import torch

from graspgen.metrics import FootContact
from graspgen.metrics import functional as F
from graspgen.metrics.plausibility import BodyReference, check_motion, hand_depth, heel_skating


def stepping(steps: int = 3, frames: int = 61, fps: float = 30.0) -> torch.Tensor:
    """Two heels ``(1, T, 2, 3)`` taking ``steps`` alternating 8-frame swings (lifted 8 cm),
    planted 3 cm up in between."""
    heels = torch.zeros(1, frames, 2, 3, dtype=torch.float64)
    heels[..., 2] = 0.03
    heels[0, :, 1, 0] = 0.15
    y = torch.zeros(2, dtype=torch.float64)
    for k in range(steps):
        foot, s = k % 2, 5 + 15 * k
        u = torch.linspace(0, 1, 9, dtype=torch.float64)
        heels[0, s : s + 9, foot, 1] = y[foot] + 0.5 * u
        heels[0, s + 1 : s + 8, foot, 2] = 0.11
        heels[0, s + 9 :, foot, 1] = y[foot] + 0.5
        y[foot] += 0.5
    return heels


def test_steps_of_a_stepping_and_a_gliding_motion():
    heels = stepping(3)
    assert F.foot_steps(heels).tolist() == [3.0]
    assert float(F.heel_contact(heels)) == 1.0  # one heel is always down
    glide = heels.clone()
    glide[..., 2] = 0.03
    glide[..., 1] = torch.linspace(0, 1, 61, dtype=torch.float64)[None, :, None]  # 0.5 m/s, never planted
    assert F.foot_steps(glide).tolist() == [0.0]
    lifted = glide.clone()
    lifted[..., 2] = 0.2
    assert float(F.heel_contact(lifted)) == 0.0 and F.foot_steps(lifted).tolist() == [0.0]
    # a speed that flickers around the threshold for a frame is no step
    flicker = heels[:, :20].clone()
    flicker[0, 10, 0, 1] += 0.01  # 0.3 m/s into frame 10 and back out of it
    assert F.foot_steps(flicker).tolist() == [1.0]  # only the real swing (frames 5-13)


def test_foot_contact_class_equals_the_functions_and_a_median_written_out():
    a, b = stepping(3), stepping(2)
    metric = FootContact()
    metric.update(a.float())
    metric.update(b.float())
    out = metric.compute()
    both = torch.cat([a, b])
    assert float(out["contact"]) == pytest.approx(float(F.heel_contact(both)))
    assert float(out["steps"]) == pytest.approx(2.5)
    speeds = F.foot_speeds(both).flatten()
    median = float(speeds.sort().values[(len(speeds) - 1) // 2])
    assert float(out["median_speed"]) == pytest.approx(median, abs=F.SPEED_BIN)
    assert float(out["median_speed"]) == 0.0  # most of the time both heels stand still


def _sphere(n: int = 1024):
    i = torch.arange(n, dtype=torch.float32) + 0.5
    phi = torch.acos(1 - 2 * i / n)
    theta = torch.pi * (1 + 5**0.5) * i
    normals = torch.stack([phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos()], -1)
    return 0.05 * normals + torch.tensor([0.0, 0.0, 1.0]), normals


def test_checks_see_a_hand_inside_the_object_and_sliding_heels():
    from graspgen.body.markers import load_marker_set

    ms = load_marker_set("f15_p22")
    points, normals = _sphere()
    markers = torch.zeros(2, 61, 143, 3)
    markers[..., 2] = 0.5
    markers[..., ms.feet, 2] = 0.03
    hand = ms.right_hand
    markers[:, :, hand] = torch.tensor([0.0, 0.0, 1.06])  # 1 cm outside the sphere
    markers[1, -1, hand[:4]] = torch.tensor([0.0, 0.0, 1.03])  # 2 cm inside
    markers[1, :, ms.heels, 1] = torch.linspace(0, 1.5, 61)[:, None]  # sliding 0.75 m/s on the floor
    assert torch.allclose(hand_depth(markers[:, -1], points, normals), torch.tensor([0.0, 0.02]), atol=2e-3)
    assert heel_skating(markers).tolist() == [0.0, 1.0]
    joints = torch.zeros(2, 61, 22, 3)
    joints[..., 2] = torch.linspace(0.1, 1.5, 22)
    ref = BodyReference.from_pose(joints[0, 0], markers[0, 0])
    reports = check_motion(joints, markers, points, normals, ref)
    assert "hand_inside_object" not in reports[0]["failed"] and "foot_skating" not in reports[0]["failed"]
    assert {"hand_inside_object", "foot_skating"} <= set(reports[1]["failed"])
    assert reports[1]["hand_depth"] == pytest.approx(0.02, abs=2e-3) and reports[1]["heel_skating"] == 1.0
