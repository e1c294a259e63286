"""Baseline rows every evaluation computes in the same run (DESIGN.md §5), as pure functions.

- Motion: linear interpolation of the start/end joints over T frames, scored as joints and,
  when a lifting function (the same LiftUp the method uses) is given, as lifted markers; and the
  ground truth itself where a metric applies to it (skating, PSKL against itself = 0).
- Grasp pose: the ground-truth grasp's contact ratio and interpenetration (APD needs several
  samples per condition, so it has no ground-truth row).

All inputs are in the motion's canonical frame (z up, floor at 0), metres, 30 fps.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import torch
from torch import Tensor

from graspgen.body.joints import FOOT_JOINTS
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.metrics import functional as F

__all__ = [
    "GraspScores",
    "MotionScores",
    "grasp_baselines",
    "grasp_scores",
    "lift_frames",
    "linear_interpolation_baseline",
    "motion_baselines",
    "motion_scores",
]

LiftFn = Callable[[Tensor], Tensor]


def linear_interpolation_baseline(
    start_joints: Tensor, end_joints: Tensor, num_frames: int = 61
) -> Tensor:
    """Straight-line motion from the start to the end joints.

    Args:
        start_joints, end_joints: ``(B, J, 3)``.
        num_frames: T (61 = 2 s at 30 fps, both ends included).

    Returns:
        ``(B, T, J, 3)``.
    """
    F._check("start_joints", start_joints, 3, "(B, J, 3)")
    F._check("end_joints", end_joints, 3, "(B, J, 3)")
    return linear_interpolation(start_joints, end_joints, num_frames)


def lift_frames(joints: Tensor, lift: LiftFn) -> Tensor:
    """Apply a per-frame joints → markers function to every frame of a motion.

    Args:
        joints: ``(B, T, J, 3)``.
        lift: maps ``(M, J, 3)`` to ``(M, N, 3)`` (e.g. a trained LiftUp's ``lift``).

    Returns:
        ``(B, T, N, 3)``.
    """
    F._check("joints", joints, 4, "(B, T, J, 3)")
    b, t = joints.shape[:2]
    markers = lift(joints.reshape(b * t, *joints.shape[2:]))
    if (
        not torch.is_tensor(markers)
        or markers.dim() != 3
        or markers.shape[0] != b * t
        or markers.shape[-1] != 3
    ):
        shape = tuple(markers.shape) if torch.is_tensor(markers) else type(markers).__name__
        raise ValueError(
            f"lift must map ({b * t}, J, 3) joints to ({b * t}, N, 3) markers, got {shape}"
        )
    return markers.reshape(b, t, *markers.shape[1:])


@dataclass(frozen=True)
class MotionScores:
    """One row of the motion table: ADE (m), foot-skating fraction, PSKL-J in both directions."""

    ade: float
    foot_skating: float
    pskl_pred_to_gt: float
    pskl_gt_to_pred: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def motion_scores(
    pred_joints: Tensor,
    gt_joints: Tensor,
    pred_markers: Tensor | None = None,
    gt_markers: Tensor | None = None,
    fps: float = 30.0,
    feet: Sequence[int] = FOOT_JOINTS,
) -> MotionScores:
    """Score predicted motions against the ground truth.

    ADE is on markers when both marker tensors are given (the paper's 3D marker accuracy), else on
    joints; skating is on the predicted foot joints; PSKL-J on the joints' accelerations.

    Args:
        pred_joints, gt_joints: ``(B, T, J, 3)``.
        pred_markers, gt_markers: ``(B, T, N, 3)`` or None.
        fps: frame rate; feet: joint indices used for skating (ankles and feet, 7, 8, 10, 11).
    """
    F._same_shape(pred_joints, gt_joints)
    if (pred_markers is None) != (gt_markers is None):
        raise ValueError("give both pred_markers and gt_markers, or neither")
    ade = (
        F.ade(pred_markers, gt_markers)
        if pred_markers is not None
        else F.ade(pred_joints, gt_joints)
    )
    skating = F.foot_skating(pred_joints[:, :, list(feet)], fps=fps)
    kl_pg, kl_gp = F.pskl(pred_joints, gt_joints, order=2)
    return MotionScores(float(ade), float(skating), float(kl_pg), float(kl_gp))


def motion_baselines(
    gt_joints: Tensor,
    gt_markers: Tensor | None = None,
    lift: LiftFn | None = None,
    fps: float = 30.0,
    feet: Sequence[int] = FOOT_JOINTS,
) -> dict[str, MotionScores]:
    """The baseline rows of the motion table for a set of ground-truth clips.

    The linear interpolation runs between each clip's first and last frame (the same start and
    end poses the method is given).

    Args:
        gt_joints: ``(B, T, J, 3)``; gt_markers: ``(B, T, N, 3)`` or None.
        lift: the method's per-frame joints → markers function; with ``gt_markers`` it adds the
            row of linear interpolation lifted to markers.

    Returns:
        ``{"linear interpolation (joints)", ["linear interpolation (lifted markers)"],
        "ground truth"}`` → :class:`MotionScores`.
    """
    F._check("gt_joints", gt_joints, 4, "(B, T, J, 3)")
    linear = linear_interpolation_baseline(gt_joints[:, 0], gt_joints[:, -1], gt_joints.shape[1])
    rows = {"linear interpolation (joints)": motion_scores(linear, gt_joints, fps=fps, feet=feet)}
    if lift is not None and gt_markers is not None:
        rows["linear interpolation (lifted markers)"] = motion_scores(
            linear, gt_joints, lift_frames(linear, lift), gt_markers, fps=fps, feet=feet
        )
    rows["ground truth"] = motion_scores(
        gt_joints, gt_joints, gt_markers, gt_markers, fps=fps, feet=feet
    )
    return rows


@dataclass(frozen=True)
class GraspScores:
    """One row of the grasp table: APD (m; NaN without samples), contact ratio (%), interpenetration (cm)."""

    apd: float
    contact_ratio_pct: float
    penetration_cm: float
    mean_penetration_cm: float
    max_penetration_cm: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def grasp_scores(markers: Tensor, hand: Sequence[int], sdf: F.SignedDistance) -> GraspScores:
    """Score grasps of one object.

    Args:
        markers: ``(K, N, 3)`` K grasps (K ≥ 2 for APD, else APD is NaN) in the object's frame.
        hand: indices of the grasping hand's points among the N markers (37 right-hand markers).
        sdf: the object's signed distance (callable ``(K, P, 3) → (K, P)``), negative inside.
    """
    F._check("markers", markers, 3, "(K, N, 3)")
    points = markers[:, list(hand)]
    apd = float(F.apd(markers)) if markers.shape[0] >= 2 else float("nan")
    return GraspScores(
        apd=apd,
        contact_ratio_pct=100.0 * float(F.contact_ratio(points, sdf)),
        penetration_cm=100.0 * float(F.penetration_depth(points, sdf)),
        mean_penetration_cm=100.0 * float(F.mean_penetration_depth(points, sdf)),
        max_penetration_cm=100.0 * float(F.max_penetration_depth(points, sdf)),
    )


def grasp_baselines(
    gt_markers: Tensor, hand: Sequence[int], sdf: F.SignedDistance
) -> dict[str, GraspScores]:
    """The ground-truth row of the grasp table for one object: ``{"ground truth": GraspScores}``.

    Args:
        gt_markers: ``(G, N, 3)`` the object's ground-truth grasp frames in its frame (APD over
            them when G ≥ 2: the diversity of the recorded grasps).
    """
    return {"ground truth": grasp_scores(gt_markers, hand, sdf)}
