"""Footsteps for a generated motion: when each foot swings and where it lands.

A deterministic motion model trained with squared errors predicts the conditional mean of the
gaits it has seen. Which foot leads and when each step starts are not determined by the start
and end poses, so the mean of many gaits is a glide: both feet slide along with the pelvis
(docs/pipeline.md, "Feet that step"). :func:`plan_steps` puts the steps back. From the
generated motion it keeps the pelvis path and its timing and, where the motion gives them, the
foot positions; from the training data (:class:`graspgen.body.gait.GaitStatistics`) it takes how many steps a
walk of that length has, how long a swing lasts and how high a foot lifts. Feet alternate,
never swing together, start where the start pose stands and end exactly where the grasp pose
stands; between its swings a foot does not move at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from graspgen.body.gait import FootPlan, GaitStatistics, plan_footsteps, swing_runs

__all__ = ["SWING_LEAD", "StepPlan", "plan_steps", "count_steps"]

WALK_STEPS = 5
"""From this many steps on, a plan's steps are spaced by the pelvis's progress, not by time
(:func:`_progress_marks`): a walk's pelvis speeds up, cruises and slows into the approach."""

SWING_LEAD = 0.15
"""Fraction of each planned swing, at its start and at its end, in which the foot only rises or
lands (:func:`graspgen.body.gait.plan_footsteps`'s ``lead``): the heel leaves and meets the floor
near-vertically, as in a walk, instead of sliding forward within the 5 cm in which heel skating is
counted — which matters most in long walks, whose steps are longer and faster."""


@dataclass
class StepPlan:
    """The footsteps of one motion.

    Attributes:
        feet: the per-frame foot trajectories (:class:`graspgen.body.gait.FootPlan`).
        steps: ``(foot, first frame, last frame, landing ankle (3,), landing yaw)`` per step,
            feet 0 = left, 1 = right.
        first_foot: the foot that steps first (``None`` without steps).
    """

    feet: FootPlan
    steps: list[tuple[int, int, int, np.ndarray, float]]
    first_foot: int | None


def _progress(pelvis_xy: np.ndarray, yaw: np.ndarray, turn_radius: float = 0.2) -> np.ndarray:
    """``(T,)`` cumulative motion of the pelvis (path length plus turning, as arc at
    ``turn_radius``), normalised to end at 1 (all zeros for a body that does not move)."""
    d = np.sqrt(np.square(np.diff(pelvis_xy, axis=0)).sum(-1) + np.square(turn_radius * np.diff(yaw)))
    arc = np.concatenate([[0.0], np.cumsum(d)])
    return arc / arc[-1] if arc[-1] > 1e-9 else arc


def plan_steps(
    pelvis_xy: np.ndarray,
    yaw: np.ndarray,
    start_ankles: np.ndarray,
    start_yaw: np.ndarray,
    end_ankles: np.ndarray,
    end_yaw: np.ndarray,
    generated_ankles: np.ndarray | None = None,
    gait: GaitStatistics | None = None,
    first_foot: int | None = None,
    hip_half_width: float = 0.085,
    min_move: float = 0.03,
) -> StepPlan:
    """Plan the footsteps of a ``T``-frame motion.

    * **How many.** ``gait.num_steps(path)`` for the pelvis path length; at least one step of
      every foot that must move more than ``min_move`` to reach its end position (a foot that
      moves less slides there over the whole motion, slower than any skating threshold).
    * **When.** The walk spans the frames where the pelvis (path and turning) covers 1–99 % of
      its motion; it is cut into equal intervals, one step each, the swing lasting
      ``gait.swing_fraction`` of it; feet alternate.
    * **Where.** A foot's last step lands exactly on its end position; every other step lands
      where the generated motion had that foot on average over the stance that follows (or, with
      no generated feet, beside the pelvis path at that time).
    * **Which foot first.** ``first_foot`` when given; else the foot whose generated position
      is further along towards its end at the first step, and on a tie the one with further to go.

    Args:
        pelvis_xy: ``(T, 2)`` the generated pelvis path; yaw: ``(T,)`` the pelvis heading
            (radians, 0 = facing +y), unwrapped.
        start_ankles, end_ankles: ``(2, 3)`` world ankles of the first and last frames
            (left, right); start_yaw, end_yaw: ``(2,)`` their foot headings.
        generated_ankles: ``(T, 2, 3)`` the generated motion's ankles, or ``None``.
        hip_half_width: sideways offset of a foot from the pelvis path when there are no
            generated ankles.

    Returns:
        :class:`StepPlan`.
    """
    gait = gait or GaitStatistics()
    t = len(pelvis_xy)
    start_ankles, end_ankles = np.asarray(start_ankles, np.float64), np.asarray(end_ankles, np.float64)
    travel = np.linalg.norm(end_ankles[:, :2] - start_ankles[:, :2], axis=-1)  # (2,)
    turn = np.abs(np.angle(np.exp(1j * (np.asarray(end_yaw) - np.asarray(start_yaw)))))
    moves = (travel > min_move) | (turn > 0.35)
    path = float(np.linalg.norm(np.diff(pelvis_xy, axis=0), axis=-1).sum())
    n = max(gait.num_steps(path), int(moves.sum())) if moves.any() else 0
    progress = _progress(pelvis_xy, yaw)
    if n == 0 or progress[-1] <= 0:
        return StepPlan(_slide(start_ankles, start_yaw, end_ankles, end_yaw, t), [], None)

    t0 = max(0, int(np.searchsorted(progress, 0.01)) - 1)
    t1 = min(t - 1, int(np.searchsorted(progress, 0.99)) + 1)
    min_swing = gait.min_swing_frames
    n = max(int(moves.sum()), min(n, int((t1 - t0) / max(min_swing / gait.swing_fraction, 1.0))))
    if not moves.all() and n > 1:  # only one foot must move: it takes every step
        n = 1
    interval = (t1 - t0) / n
    swing = max(float(min_swing), gait.swing_fraction * interval)

    if first_foot is None:
        first_foot = _leading_foot(generated_ankles, start_ankles, end_ankles, travel, int(t0 + interval))
    if not moves.all():
        first_foot = int(np.argmax(moves))
    feet = [(first_foot + k) % 2 if moves.all() else first_foot for k in range(n)]
    if n >= WALK_STEPS:
        starts = _progress_marks(progress, t0, t1, n)
        lengths = [max(float(min_swing), gait.swing_fraction * (b - a)) for a, b in zip(starts, starts[1:])]
    else:
        starts = [t0 + k * interval for k in range(n + 1)]
        lengths = [swing] * n
    windows = []
    for k in range(n):
        s = starts[k]
        e = min(s + lengths[k], t - 1.0)
        if k + 1 < n:  # a foot lands before the other lifts off: never both in the air
            e = max(min(e, starts[k + 1] - 1.0), s + 1.0)
        windows.append((int(round(s)), int(round(e))))
    last_of = {f: max(k for k in range(n) if feet[k] == f) for f in set(feet)}
    ankle_z = 0.5 * (start_ankles[:, 2] + end_ankles[:, 2])
    steps = []
    for k, f in enumerate(feet):
        s, e = windows[k]
        if k == last_of[f]:
            target, target_yaw = end_ankles[f], float(end_yaw[f])
        else:
            nxt = next(j for j in range(k + 1, n) if feet[j] == f)
            stance = np.arange(e, max(e + 1, windows[nxt][0]))
            mid = int(stance[len(stance) // 2])
            target_yaw = float(yaw[mid])
            if generated_ankles is not None:
                xy = np.asarray(generated_ankles)[stance, f, :2].mean(0)
            else:
                right = np.array([math.cos(target_yaw), math.sin(target_yaw)])
                xy = pelvis_xy[mid] + (2 * f - 1) * hip_half_width * right
            target = np.r_[xy, ankle_z[f]]
        steps.append((f, s, e, target, target_yaw))
    plan = plan_footsteps(
        t, start_ankles, np.asarray(start_yaw, np.float64), steps, gait.lift, gait.swing_pitch, lead=SWING_LEAD
    )
    for f in range(2):
        if not moves[f]:  # the foot that stays slides the last millimetres over the whole motion
            slide = _slide(start_ankles, start_yaw, end_ankles, end_yaw, t)
            plan.ankle[:, f], plan.yaw[:, f] = slide.ankle[:, f], slide.yaw[:, f]
    return StepPlan(plan, steps, first_foot)


def _progress_marks(progress: np.ndarray, t0: int, t1: int, n: int) -> list[float]:
    """The ``n + 1`` frames (fractional) at which the ``n`` steps of a walk start (the last: where
    it ends): each step covers an equal share of the pelvis's progress, the first and the last
    half a share (a walk starts and stops with a half step), so that the feet keep up with a
    pelvis that speeds up from rest, and the last step but one does not land its foot far ahead
    of a pelvis still on its way."""
    share = np.r_[0.0, (np.arange(1, n) - 0.5) / (n - 1), 1.0]
    levels = progress[t0] + share * (progress[t1] - progress[t0])
    frames = np.arange(t0, t1 + 1, dtype=np.float64)
    return np.interp(levels, np.maximum.accumulate(progress[t0 : t1 + 1]), frames).tolist()


def _leading_foot(generated, start, end, travel, frame: int) -> int:
    if generated is not None:
        g = np.asarray(generated)[min(frame, len(generated) - 1), :, :2]
        ahead = np.linalg.norm(g - start[:, :2], axis=-1) / np.maximum(travel, 1e-6)
        if abs(ahead[0] - ahead[1]) > 0.05:
            return int(np.argmax(ahead))
    return int(np.argmax(travel)) if abs(travel[0] - travel[1]) > 0.01 else 0


def _slide(start_ankles, start_yaw, end_ankles, end_yaw, t: int) -> FootPlan:
    """Both feet moved smoothly from their start to their end over ``t`` frames (planted)."""
    u = (np.arange(t) / max(t - 1, 1))[:, None]
    u = u * u * (3 - 2 * u)
    ankle = start_ankles[None] + u[..., None] * (end_ankles - start_ankles)[None]
    dyaw = np.angle(np.exp(1j * (np.asarray(end_yaw) - np.asarray(start_yaw))))
    yaw = np.asarray(start_yaw)[None] + u * dyaw[None]
    return FootPlan(ankle=ankle, yaw=yaw, planted=np.ones((t, 2), bool), pitch=np.zeros((t, 2)))


def count_steps(planted: np.ndarray) -> int:
    """Swings in a ``(T, 2)`` planted-feet mask: runs of unplanted frames, summed over feet."""
    return sum(len(swing_runs(np.asarray(planted)[:, f])) for f in range(planted.shape[1]))
