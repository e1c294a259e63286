"""Baseline rows: linear interpolation (joints and lifted), ground truth, grasp scores."""

from __future__ import annotations

import math

import pytest
import torch

from graspgen.body import FOOT_JOINTS
from graspgen.metrics import baselines as B
from graspgen.metrics import functional as F


def _clips(b: int = 3, t: int = 21, j: int = 22) -> torch.Tensor:
    torch.manual_seed(0)
    joints = torch.randn(b, t, j, 3, dtype=torch.float64).cumsum(1) * 0.01
    joints[..., 2] += 0.5
    return joints


def test_linear_baseline_runs_between_the_clip_ends():
    gt = _clips()
    linear = B.linear_interpolation_baseline(gt[:, 0], gt[:, -1], gt.shape[1])
    assert linear.shape == gt.shape
    torch.testing.assert_close(linear[:, 0], gt[:, 0])
    torch.testing.assert_close(linear[:, -1], gt[:, -1])
    torch.testing.assert_close(
        linear[:, 1] - linear[:, 0], (gt[:, -1] - gt[:, 0]) / (gt.shape[1] - 1)
    )
    with pytest.raises(ValueError, match=r"start_joints must have shape \(B, J, 3\)"):
        B.linear_interpolation_baseline(gt[0, 0], gt[0, -1])


def test_motion_baselines_rows():
    gt = _clips()
    lift_matrix = torch.randn(30, 22, dtype=torch.float64)

    def lift(joints):  # a fixed linear joints → 30 "markers" map stands in for LiftUp
        return torch.einsum("nj,mjd->mnd", lift_matrix, joints)

    gt_markers = B.lift_frames(gt, lift)
    rows = B.motion_baselines(gt, gt_markers, lift)
    assert list(rows) == [
        "linear interpolation (joints)",
        "linear interpolation (lifted markers)",
        "ground truth",
    ]

    linear = B.linear_interpolation_baseline(gt[:, 0], gt[:, -1], gt.shape[1])
    joints_row = rows["linear interpolation (joints)"]
    assert joints_row.ade == pytest.approx(float(F.ade(linear, gt)))
    assert joints_row.foot_skating == pytest.approx(
        float(F.foot_skating(linear[:, :, list(FOOT_JOINTS)]))
    )
    kl = F.pskl(linear, gt)
    assert (joints_row.pskl_pred_to_gt, joints_row.pskl_gt_to_pred) == pytest.approx(
        (float(kl[0]), float(kl[1]))
    )
    # A straight line has no acceleration: its spectrum is flat, so KL(gt ‖ linear) ≤ log(T − 2).
    assert 0 < joints_row.pskl_gt_to_pred <= math.log(gt.shape[1] - 2) + 1e-9

    lifted = rows["linear interpolation (lifted markers)"]
    assert lifted.ade == pytest.approx(float(F.ade(B.lift_frames(linear, lift), gt_markers)))

    truth = rows["ground truth"]
    assert truth.ade == 0.0
    assert truth.pskl_pred_to_gt == pytest.approx(0.0, abs=1e-12)
    assert truth.foot_skating == pytest.approx(float(F.foot_skating(gt[:, :, list(FOOT_JOINTS)])))
    assert set(truth.as_dict()) == {"ade", "foot_skating", "pskl_pred_to_gt", "pskl_gt_to_pred"}


def test_motion_scores_and_lift_errors():
    gt = _clips(b=2, t=8)
    with pytest.raises(ValueError, match="both pred_markers and gt_markers"):
        B.motion_scores(gt, gt, pred_markers=torch.zeros(2, 8, 5, 3))
    with pytest.raises(
        ValueError, match=r"lift must map \(16, J, 3\) joints to \(16, N, 3\) markers"
    ):
        B.lift_frames(gt, lambda j: j.reshape(-1, 3))
    assert B.motion_baselines(gt).keys() == {"linear interpolation (joints)", "ground truth"}


def test_grasp_scores_on_a_sphere():
    def sdf(points):
        return points.norm(dim=-1) - 0.05

    markers = torch.zeros(4, 6, 3)
    markers[:, :3, 0] = 0.051  # three hand markers 1 mm outside the sphere: contact
    markers[:, 3:, 0] = 0.04  # three 1 cm inside (not hand markers)
    markers[1:, :, 1] = 0.001 * torch.arange(1, 4)[:, None]  # a little diversity
    rows = B.grasp_baselines(markers, hand=[0, 1, 2, 3], sdf=sdf)
    gt = rows["ground truth"]
    assert gt.apd == pytest.approx(float(F.apd(markers)))
    assert gt.contact_ratio_pct == pytest.approx(75.0)  # 3 of the 4 hand points
    assert gt.penetration_cm == pytest.approx(1.0, abs=0.01)  # one point ≈ 1 cm deep per sample
    assert gt.max_penetration_cm == pytest.approx(1.0, abs=0.01)
    assert gt.mean_penetration_cm == pytest.approx(0.25, abs=0.0025)
    assert math.isnan(B.grasp_scores(markers[:1], [0], sdf).apd)
