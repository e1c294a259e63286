"""Each metric against a numpy loop written from its formula, plus analytic cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
import trimesh

from graspgen.geometry import MeshSDF
from graspgen.metrics import functional as F

# ---- numpy references, written from the formulas in docs/metrics.md ---------------------------


def apd_reference(samples: np.ndarray) -> float:
    per_condition = []
    for cond in samples:
        pairs = [np.sqrt(((cond[i] - cond[j]) ** 2).sum()) for i, j in itertools.combinations(range(len(cond)), 2)]
        per_condition.append(np.mean(pairs))
    return float(np.mean(per_condition))


def ade_reference(pred: np.ndarray, target: np.ndarray) -> float:
    total, count = 0.0, 0
    for b, t, n in np.ndindex(*pred.shape[:3]):
        total += math.sqrt(((pred[b, t, n] - target[b, t, n]) ** 2).sum())
        count += 1
    return total / count


def min_ade_reference(pred: np.ndarray, target: np.ndarray) -> float:
    return float(
        np.mean(
            [
                min(ade_reference(pred[b, k][None], target[b][None]) for k in range(pred.shape[1]))
                for b in range(pred.shape[0])
            ]
        )
    )


def pskl_reference(pred: np.ndarray, target: np.ndarray, order: int) -> tuple[float, float]:
    def diff(x):
        for _ in range(order):
            x = x[:, 1:] - x[:, :-1]
        return x

    p_all, t_all = diff(pred), diff(target)
    kl_pq, kl_qp = [], []
    for j in range(pred.shape[2]):
        for c in range(3):
            if np.std(t_all[:, :, j, c]) < 1e-4:
                continue
            p = sum(np.abs(np.fft.fft(p_all[b, :, j, c])) ** 2 for b in range(len(pred))) + 1e-8
            q = sum(np.abs(np.fft.fft(t_all[b, :, j, c])) ** 2 for b in range(len(pred))) + 1e-8
            p, q = p / p.sum(), q / q.sum()
            kl_pq.append(sum(p[f] * math.log(p[f] / q[f]) for f in range(len(p))))
            kl_qp.append(sum(q[f] * math.log(q[f] / p[f]) for f in range(len(p))))
    return float(np.mean(kl_pq)), float(np.mean(kl_qp))


def foot_skating_reference(feet: np.ndarray, fps: float, height: float, speed: float, offsets=None) -> float:
    skating, total = 0, 0
    for b in range(feet.shape[0]):
        for t in range(1, feet.shape[1]):
            for f in range(feet.shape[2]):
                o = 0.0 if offsets is None else offsets[b, f]
                low = min(feet[b, t - 1, f, 2], feet[b, t, f, 2]) - o <= height
                v = math.hypot(*(feet[b, t, f, :2] - feet[b, t - 1, f, :2])) * fps
                skating += int(low and v > speed)
                total += 1
    return skating / total


def sphere_sdf(points: torch.Tensor, radius: float = 0.05) -> torch.Tensor:
    return points.norm(dim=-1) - radius


# ---- random inputs vs references -------------------------------------------------------------


def test_apd_matches_reference():
    samples = torch.randn(3, 5, 7, 3, dtype=torch.float64)
    assert float(F.apd(samples)) == pytest.approx(apd_reference(samples.numpy()), rel=1e-12)
    assert float(F.apd(samples[1])) == pytest.approx(apd_reference(samples[1:2].numpy()), rel=1e-12)


def test_ade_and_min_ade_match_reference():
    pred, target = torch.randn(2, 4, 5, 3), torch.randn(2, 4, 5, 3)
    assert float(F.ade(pred, target)) == pytest.approx(ade_reference(pred.numpy(), target.numpy()), rel=1e-6)
    multi = torch.randn(3, 4, 6, 5, 3)
    tgt = torch.randn(3, 6, 5, 3)
    assert float(F.min_ade(multi, tgt)) == pytest.approx(min_ade_reference(multi.numpy(), tgt.numpy()), rel=1e-6)


@pytest.mark.parametrize("order", [0, 1, 2])
def test_pskl_matches_reference(order):
    torch.manual_seed(order)
    pred = torch.randn(4, 16, 3, 3, dtype=torch.float64).cumsum(1)
    target = torch.randn(4, 16, 3, 3, dtype=torch.float64).cumsum(1)
    target[:, :, 1, 2] = 0.3  # a constant series: dropped (its std over the target set is 0)
    ours = F.pskl(pred, target, order=order)
    ref = pskl_reference(pred.numpy(), target.numpy(), order)
    assert float(ours[0]) == pytest.approx(ref[0], rel=1e-9)
    assert float(ours[1]) == pytest.approx(ref[1], rel=1e-9)
    assert ours[0] > 0 and ours[1] > 0


def test_foot_skating_matches_reference():
    torch.manual_seed(3)
    feet = torch.rand(3, 20, 4, 3, dtype=torch.float64) * torch.tensor([0.01, 0.01, 0.1], dtype=torch.float64)
    feet = feet.cumsum(1) * torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64) + feet * torch.tensor([0, 0, 1.0])
    ours = float(F.foot_skating(feet))
    assert ours == pytest.approx(foot_skating_reference(feet.numpy(), 30.0, 0.05, 0.075), abs=1e-12)
    assert 0 < ours < 1  # the random walk exercises both outcomes


def test_foot_skating_counts_ankles_above_their_planted_height():
    """Gliding feet whose ankles stand 8 cm up: with no offset the ankles never count and halve the
    figure; with their planted heights (from the clip) every gliding joint counts."""
    t = torch.arange(10, dtype=torch.float64)
    joints = torch.zeros(2, 10, 4, 3, dtype=torch.float64)
    joints[..., 1] = 0.02 * t[None, :, None]  # 0.6 m/s, all four joints
    joints[:, :, :2, 2] = 0.08  # ankles
    joints[:, :, 2:, 2] = 0.03  # feet
    assert float(F.foot_skating(joints)) == 0.5  # the old, diluted figure
    planted = F.planted_heights(joints)
    torch.testing.assert_close(planted, torch.tensor([[0.08, 0.08, 0.03, 0.03]] * 2, dtype=torch.float64))
    assert float(F.foot_skating(joints, floor_offsets=planted)) == 1.0
    assert float(F.foot_skating(joints, floor_offsets=planted[0])) == 1.0  # (F,) broadcasts
    # against the loop reference on a random walk with random offsets
    torch.manual_seed(5)
    feet = torch.rand(3, 20, 4, 3, dtype=torch.float64) * torch.tensor([0.01, 0.01, 0.15], dtype=torch.float64)
    feet = feet.cumsum(1) * torch.tensor([1.0, 1.0, 0.0], dtype=torch.float64) + feet * torch.tensor([0, 0, 1.0])
    offsets = torch.rand(3, 4, dtype=torch.float64) * 0.1
    ours = float(F.foot_skating(feet, floor_offsets=offsets))
    assert ours == pytest.approx(foot_skating_reference(feet.numpy(), 30.0, 0.05, 0.075, offsets.numpy()), abs=1e-12)
    with pytest.raises(ValueError, match=r"floor_offsets must be \(F,\) or \(B, F\)"):
        F.foot_skating(feet, floor_offsets=torch.zeros(3))


def test_contact_and_penetration_match_reference():
    points = torch.randn(4, 50, 3, dtype=torch.float64) * 0.05
    d = sphere_sdf(points).numpy()
    contact_ref = np.mean([np.mean(np.abs(d[b]) < 0.003) for b in range(4)])
    depth = np.maximum(0.0, -d)
    assert float(F.contact_ratio(points, sphere_sdf)) == pytest.approx(contact_ref, abs=1e-12)
    assert float(F.penetration_depth(points, sphere_sdf)) == pytest.approx(np.mean(depth.sum(1)), rel=1e-12)
    assert float(F.mean_penetration_depth(points, sphere_sdf)) == pytest.approx(np.mean(depth.mean(1)), rel=1e-12)
    assert float(F.max_penetration_depth(points, sphere_sdf)) == pytest.approx(np.mean(depth.max(1)), rel=1e-12)
    # A precomputed tensor of signed distances gives the same as the callable.
    assert float(F.penetration_depth(points, sphere_sdf(points))) == float(F.penetration_depth(points, sphere_sdf))


# ---- analytic cases --------------------------------------------------------------------------


def test_apd_analytic():
    one = torch.randn(1, 10, 3)
    assert float(F.apd(one.expand(6, 10, 3))) == 0.0  # identical samples
    # Two samples that differ by the same vector a at every marker: ‖a‖·sqrt(N).
    a = torch.tensor([0.03, -0.04, 0.0])
    pair = torch.stack([one[0], one[0] + a])
    assert float(F.apd(pair)) == pytest.approx(0.05 * math.sqrt(10), rel=1e-6)


def test_ade_analytic():
    target = torch.randn(2, 5, 4, 3)
    assert float(F.ade(target + torch.tensor([0.0, 0.3, 0.4]), target)) == pytest.approx(0.5, rel=1e-6)
    samples = torch.stack([target + 1.0, target + 0.1, target - 0.5], dim=1)  # (B, K, T, N, 3)
    assert float(F.min_ade(samples, target)) == pytest.approx(0.1 * math.sqrt(3), rel=1e-5)


def test_pskl_of_identical_sets_and_scale_invariance():
    x = torch.randn(3, 20, 2, 3, dtype=torch.float64).cumsum(1)
    kl = F.pskl(x, x)
    assert float(kl[0]) == pytest.approx(0.0, abs=1e-12) and float(kl[1]) == pytest.approx(0.0, abs=1e-12)
    # Spectra are normalised over frequency: scaling the prediction changes nothing.
    kl = F.pskl(2.5 * x, x)
    assert float(kl[0]) == pytest.approx(0.0, abs=1e-9)
    # Nothing moves: no series is kept.
    still = torch.zeros(2, 10, 2, 3)
    assert all(math.isnan(float(v)) for v in F.pskl(still, still))


def test_standing_still_never_skates_and_sliding_always_does():
    t = torch.arange(30, dtype=torch.float64) / 30.0
    still = torch.zeros(2, 30, 4, 3, dtype=torch.float64)
    assert float(F.foot_skating(still)) == 0.0
    sliding = torch.zeros(2, 30, 4, 3, dtype=torch.float64)
    sliding[..., 0] = 0.10 * t[None, :, None]  # 10 cm/s along x, on the floor
    assert float(F.foot_skating(sliding)) == 1.0
    slow = sliding.clone()
    slow[..., 0] = 0.05 * t[None, :, None]  # 5 cm/s: below 75 mm/s
    assert float(F.foot_skating(slow)) == 0.0
    lifted = sliding.clone()
    lifted[..., 2] = 0.2  # sliding in the air is not skating
    assert float(F.foot_skating(lifted)) == 0.0


def test_half_inside_a_box_gives_expected_contact_and_penetration():
    box = MeshSDF.from_trimesh(trimesh.creation.box((0.2, 0.2, 0.2)))  # top face at z = 0.1
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.05, 0.05, size=(2, 40, 2))
    z = np.concatenate([np.full((2, 20, 1), 0.08), np.full((2, 20, 1), 0.101)], axis=1)  # 2 cm in, 1 mm out
    points = torch.tensor(np.concatenate([xy, z], axis=-1), dtype=torch.float32)
    assert float(F.contact_ratio(points, box)) == pytest.approx(0.5)  # only the 1 mm ones touch
    assert float(F.penetration_depth(points, box)) == pytest.approx(20 * 0.02, rel=1e-4)
    assert float(F.mean_penetration_depth(points, box)) == pytest.approx(0.01, rel=1e-4)
    assert float(F.max_penetration_depth(points, box)) == pytest.approx(0.02, rel=1e-4)


def test_sphere_signed_distance_at_known_points():
    points = torch.tensor([[[0.0, 0.0, 0.0], [0.051, 0.0, 0.0], [0.0, 0.04, 0.0], [0.0, 0.0, 0.2]]])
    assert float(F.contact_ratio(points, sphere_sdf)) == pytest.approx(0.25)  # only the 1 mm one
    assert float(F.penetration_depth(points, sphere_sdf)) == pytest.approx(0.05 + 0.01)
    assert float(F.max_penetration_depth(points, sphere_sdf)) == pytest.approx(0.05)


# ---- bad input -------------------------------------------------------------------------------


def test_bad_shapes_raise_clear_errors():
    with pytest.raises(ValueError, match=r"samples must have shape \(C, K, N, 3\)"):
        F.apd(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="at least 2 samples"):
        F.apd(torch.zeros(1, 5, 3))
    with pytest.raises(ValueError, match="same shape"):
        F.ade(torch.zeros(1, 2, 3, 3), torch.zeros(1, 2, 4, 3))
    with pytest.raises(ValueError, match="K axis"):
        F.min_ade(torch.zeros(1, 2, 3, 4, 3), torch.zeros(1, 3, 5, 3))
    with pytest.raises(ValueError, match="more than order=2 frames"):
        F.pskl(torch.zeros(1, 2, 3, 3), torch.zeros(1, 2, 3, 3))
    with pytest.raises(ValueError, match=r"feet must have shape \(B, T, F, 3\)"):
        F.foot_skating(torch.zeros(3, 4, 3))
    with pytest.raises(ValueError, match="sdf must give signed distances of shape"):
        F.contact_ratio(torch.zeros(2, 5, 3), lambda p: p.norm(dim=-1).flatten())
