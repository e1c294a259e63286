"""Foot height, whole-body–object penetration and bone-length consistency over the motion:
functions against hand-made cases and loops, classes (batched) against the functions."""

from __future__ import annotations

import pytest
import torch

from graspgen.body.joints import JOINT_PARENTS
from graspgen.metrics import BodyObjectPenetration, BoneLengthConsistency, FootHeight
from graspgen.metrics import functional as F


def sphere_sdf(points: torch.Tensor) -> torch.Tensor:
    return points.norm(dim=-1) - 0.05


def test_foot_height_of_a_rising_body():
    # two feet; the lower one decides. Frame heights of the lowest foot: 0.02, 0.02, 0.12, 0.22, -0.03
    low = torch.tensor([0.02, 0.02, 0.12, 0.22, -0.03], dtype=torch.float64)
    feet = torch.zeros(1, 5, 2, 3, dtype=torch.float64)
    feet[0, :, 0, 2] = low
    feet[0, :, 1, 2] = low + 0.3
    assert float(F.mean_foot_height(feet)) == pytest.approx(float(low.mean()))
    assert float(F.floating_fraction(feet)) == pytest.approx(2 / 5)  # > 10 cm
    assert float(F.sinking_fraction(feet)) == pytest.approx(1 / 5)  # < -2 cm
    assert float(F.floating_fraction(feet, threshold=0.2)) == pytest.approx(1 / 5)
    # a loop over frames
    mins = [min(float(feet[0, t, f, 2]) for f in range(2)) for t in range(5)]
    torch.testing.assert_close(F.lowest_foot_height(feet)[0], torch.tensor(mins, dtype=torch.float64))


def test_a_body_rising_13_cm_shows_in_foot_height_though_it_skates_less():
    torch.manual_seed(0)
    walk = torch.zeros(4, 30, 2, 3)
    walk[..., 0] = torch.linspace(0, 1, 30)[None, :, None]  # sliding along x near the floor
    walk[..., 2] = 0.03
    risen = walk.clone()
    risen[..., 2] += 0.13
    assert float(F.foot_skating(risen)) < float(F.foot_skating(walk))
    assert float(F.mean_foot_height(risen)) == pytest.approx(float(F.mean_foot_height(walk)) + 0.13, abs=1e-6)
    assert float(F.floating_fraction(risen)) == 1.0 and float(F.floating_fraction(walk)) == 0.0


def test_body_object_penetration_of_known_points():
    # frame 0: one point 2 cm inside a 5 cm sphere (3 cm from centre), one far; frame 1: two points 1 mm and 4 cm inside
    pts = torch.tensor([[[0.03, 0, 0], [1.0, 0, 0]], [[0.049, 0, 0], [0, 0.01, 0]]], dtype=torch.float64)
    depth, inside = F.body_object_penetration(pts, sphere_sdf)
    assert float(depth) == pytest.approx((0.02 + 0.001 + 0.04) / 2)
    assert float(inside) == pytest.approx((1 + 1) / 2)  # the 1 mm one is within the 5 mm margin
    assert float(F.body_object_penetration(pts, sphere_sdf, margin=0.0)[1]) == pytest.approx(1.5)
    # precomputed distances give the same
    d = sphere_sdf(pts)
    assert float(F.body_object_penetration(pts, d)[0]) == pytest.approx(float(depth))


def _skeleton(frames: int = 6) -> torch.Tensor:
    torch.manual_seed(1)
    rest = torch.randn(22, 3, dtype=torch.float64) * 0.3
    return rest.expand(frames, 22, 3).clone()


def test_rigid_motion_keeps_bone_lengths():
    j = _skeleton()
    shift = torch.linspace(0, 1, 6, dtype=torch.float64)[:, None, None] * torch.tensor(
        [1.0, 0.5, 0.0], dtype=torch.float64
    )
    std, dev = F.bone_length_consistency((j + shift)[None])
    assert float(std) == pytest.approx(0, abs=1e-12) and float(dev) == pytest.approx(0, abs=1e-12)


def test_bone_length_consistency_against_a_loop():
    torch.manual_seed(2)
    j = torch.randn(3, 7, 22, 3, dtype=torch.float64)
    std, dev = F.bone_length_consistency(j)
    stds, devs = [], []
    for b in range(3):
        worst = 0.0
        for c, p in enumerate(JOINT_PARENTS):
            if p < 0:
                continue
            lengths = torch.stack([(j[b, t, c] - j[b, t, p]).norm() for t in range(7)])
            stds.append(float(lengths.std(correction=0)))
            worst = max(worst, float(((lengths - lengths[0]).abs() / max(float(lengths[0]), 0.2)).max()))
        devs.append(worst)
    assert float(std) == pytest.approx(sum(stds) / len(stds), rel=1e-12)
    assert float(dev) == pytest.approx(sum(devs) / len(devs), rel=1e-12)


def test_a_shrinking_bone_is_seen():
    j = _skeleton(5)
    # move the left knee (joint 4, child of 1) along its bone: the thigh loses 10 % in the last frame
    bone = j[-1, 4] - j[-1, 1]
    j[-1, 4:5] = j[-1, 1] + 0.9 * bone
    std, dev = F.bone_length_consistency(j[None])
    length = float(bone.norm())
    assert float(dev) == pytest.approx(0.1 * length / max(length, 0.2), rel=1e-9)
    assert float(std) > 0
    with pytest.raises(ValueError, match="parents"):
        F.bone_length_consistency(torch.zeros(1, 3, 5, 3))


def test_classes_accumulate_like_the_functions():
    torch.manual_seed(3)
    feet = torch.randn(7, 9, 4, 3) * 0.1
    points = torch.randn(7 * 9, 20, 3) * 0.05
    joints = torch.randn(7, 9, 22, 3)
    fh, pen, bones = FootHeight(), BodyObjectPenetration(), BoneLengthConsistency()
    for lo, hi in ((0, 2), (2, 6), (6, 7)):
        fh.update(feet[lo:hi])
        pen.update(points[lo * 9 : hi * 9], sphere_sdf)
        bones.update(joints[lo:hi])
    close = dict(rel=1e-12, abs=1e-15)
    h = fh.compute()
    assert float(h["mean_height"]) == pytest.approx(float(F.mean_foot_height(feet)), **close)
    assert float(h["floating"]) == pytest.approx(float(F.floating_fraction(feet)), **close)
    assert float(h["sinking"]) == pytest.approx(float(F.sinking_fraction(feet)), **close)
    p, ref = pen.compute(), F.body_object_penetration(points, sphere_sdf)
    assert float(p["depth"]) == pytest.approx(float(ref[0]), **close)
    assert float(p["inside"]) == pytest.approx(float(ref[1]), **close)
    b, ref = bones.compute(), F.bone_length_consistency(joints)
    assert float(b["std"]) == pytest.approx(float(ref[0]), **close)
    assert float(b["max_deviation"]) == pytest.approx(float(ref[1]), **close)
    for m in (fh, pen, bones):
        assert m._reductions and all(
            fx is torch.sum or getattr(fx, "__name__", "") == "dim_zero_sum" for fx in m._reductions.values()
        ), type(m).__name__
