"""Gait building blocks of the procedural body: easing, a footstep planner with planted feet, and
the pelvis-height limit that keeps planted feet reachable. The synthetic motions are made with
them, and the motion refinement (:mod:`graspgen.refine`) plants the feet of generated motions
with them.

Arrays here are numpy ``float64`` per sequence (``T`` frames); the kinematics are torch.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.geometry.rotations import euler_to_matrix

__all__ = [
    "smoothstep",
    "ease_window",
    "FootPlan",
    "plan_footsteps",
    "max_pelvis_height",
    "GaitStatistics",
    "swing_runs",
]


def smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x² − 2x³`` on ``[0, 1]`` (clamped): zero velocity at both ends."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def ease_window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """``(T,)`` 0 before ``start``, 1 after ``end``, eased in between (times in frames or seconds)."""
    return smoothstep((t - start) / max(end - start, 1e-9))


@dataclass
class FootPlan:
    """Per-frame foot trajectory of both feet (left, right).

    Attributes:
        ankle: ``(T, 2, 3)`` world ankle positions.
        yaw: ``(T, 2)`` foot headings.
        planted: ``(T, 2)`` bool, the foot is on the floor and not moving.
        pitch: ``(T, 2)`` toe-down pitch during swings (0 when planted).
    """

    ankle: np.ndarray
    yaw: np.ndarray
    planted: np.ndarray
    pitch: np.ndarray


def _unwrap_to(a: float, ref: float) -> float:
    return ref + (a - ref + np.pi) % (2 * np.pi) - np.pi


def plan_footsteps(
    num_frames: int,
    start_ankle: np.ndarray,
    start_yaw: np.ndarray,
    steps: list[tuple[int, int, int, np.ndarray, float]],
    lift: float = 0.07,
    swing_pitch: float = 0.4,
    lead: float = 0.0,
) -> FootPlan:
    """Foot trajectories from a list of steps; between steps a foot stays exactly where it landed.

    Args:
        start_ankle: ``(2, 3)`` initial ankle positions; start_yaw: ``(2,)``.
        steps: ``(foot 0|1, first frame, last frame, target ankle (3,), target yaw)``; a foot's
            steps must not overlap in time.
        lift: swing height (m).
        swing_pitch: toe-down pitch at mid-swing (rad), so the ankle stays within its limits.
        lead: the fraction of each swing at its start and at its end in which the foot only
            rises (lands) and does not yet (no longer) move forward: a heel that leaves and meets
            the floor vertically instead of sliding near it, the toe-down pitch eased in and out
            (``sin²``) with it (0: forward from the first frame, pitch ``sin``).
    """
    ankle = np.repeat(start_ankle[None].astype(np.float64), num_frames, 0)
    yaw = np.repeat(np.asarray(start_yaw, dtype=np.float64)[None], num_frames, 0)
    planted = np.ones((num_frames, 2), dtype=bool)
    pitch = np.zeros((num_frames, 2))
    current = [start_ankle[0].astype(np.float64), start_ankle[1].astype(np.float64)]
    current_yaw = [float(start_yaw[0]), float(start_yaw[1])]
    for foot, s, e, target, target_yaw in sorted(steps, key=lambda st: st[1]):
        s, e = int(s), int(min(e, num_frames - 1))
        if e <= s:
            continue
        target_yaw = _unwrap_to(float(target_yaw), current_yaw[foot])
        frames = np.arange(s, num_frames)
        a = lead * (e - s)
        u = smoothstep((frames - s - a) / max(e - s - 2 * a, 1e-9))
        ankle[s:, foot] = current[foot] + u[:, None] * (np.asarray(target) - current[foot])
        yaw[s:, foot] = current_yaw[foot] + u * (target_yaw - current_yaw[foot])
        span = np.arange(s, e + 1)
        bump = np.sin(np.pi * (span - s) / (e - s))
        ankle[span, foot, 2] += lift * bump
        # with a lead the pitch eases in and out too, so the heel does not swing back near the floor
        pitch[span, foot] = -swing_pitch * (bump if lead == 0 else bump**2)
        planted[s + 1 : e, foot] = False
        current[foot] = np.asarray(target, dtype=np.float64)
        current_yaw[foot] = target_yaw
    return FootPlan(ankle=ankle, yaw=yaw, planted=planted, pitch=pitch)


def max_pelvis_height(
    body: ProceduralBody,
    root_angles: np.ndarray,
    pelvis_xy: np.ndarray,
    ankle: np.ndarray,
    betas: np.ndarray | None = None,
    reach: float = 0.99,
) -> np.ndarray:
    """``(T,)`` highest pelvis at which both ankle targets stay within ``reach`` of the leg length
    (numpy form of :func:`graspgen.body.kinematics.reachable_pelvis_height`).

    Args:
        root_angles: ``(T, 3)`` pelvis Euler angles; pelvis_xy: ``(T, 2)``; ankle: ``(T, 2, 3)``;
        betas: ``(4,)`` shared by every frame.
    """
    from graspgen.body.kinematics import reachable_pelvis_height

    t = root_angles.shape[0]
    b = None if betas is None else torch.as_tensor(betas, dtype=torch.float64).reshape(1, -1).expand(t, -1)
    z = reachable_pelvis_height(
        body,
        euler_to_matrix(torch.as_tensor(root_angles, dtype=torch.float64)),
        torch.as_tensor(pelvis_xy, dtype=torch.float64),
        torch.as_tensor(ankle, dtype=torch.float64),
        b,
        reach,
    )
    return z.numpy()


def swing_runs(planted: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` frames of the swings of one foot: the runs of unplanted frames of
    ``planted (T,)`` that start and end inside the sequence (a foot already in the air at the
    first or last frame is not counted as a step)."""
    m = np.concatenate([[False], ~np.asarray(planted, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    return [(int(s), int(e)) for s, e in runs if s > 0 and e < len(planted)]


@dataclass
class GaitStatistics:
    """How the training data steps (fitted by :meth:`from_clips`; defaults: the built-in
    synthetic ``small`` data's train clips).

    Attributes:
        steps_intercept, steps_per_metre: the number of steps of a clip is
            ``round(steps_intercept + steps_per_metre · path)``, ``path`` the pelvis's
            horizontal path length in metres (least squares over the training clips).
        swing_fraction: a swing's share of the time between two step starts.
        lift: how high an ankle rises at mid-swing (metres).
        swing_pitch: toe-down pitch of a foot at mid-swing (radians).
        min_swing_frames: the shortest swing.
        source: where the numbers come from.
    """

    steps_intercept: float = 1.5
    steps_per_metre: float = 1.9
    swing_fraction: float = 0.85
    lift: float = 0.06
    swing_pitch: float = 0.4
    min_swing_frames: int = 6
    source: str = "defaults"

    def num_steps(self, path_length: float) -> int:
        """Steps for a walk whose pelvis path is ``path_length`` metres long."""
        return max(0, int(round(self.steps_intercept + self.steps_per_metre * path_length)))

    @classmethod
    def from_clips(
        cls,
        pelvis_paths: list[np.ndarray],
        foot_contact: list[np.ndarray],
        ankle_heights: list[np.ndarray] | None = None,
        source: str = "clips",
    ) -> GaitStatistics:
        """Fit the statistics to clips.

        Args:
            pelvis_paths: per clip ``(T, 2)`` horizontal pelvis positions.
            foot_contact: per clip ``(T, 4)`` contact labels of the heels and toes (LHEL, RHEL,
                LTOE, RTOE, as the caches store them); a foot swings while neither its heel nor
                its toe is in contact.
            ankle_heights: per clip ``(T, 2)`` ankle heights, for the lift (optional).
        """
        lengths, steps, swings, lifts = [], [], [], []
        for i, (path, contact) in enumerate(zip(pelvis_paths, foot_contact, strict=True)):
            lengths.append(float(np.linalg.norm(np.diff(path, axis=0), axis=-1).sum()))
            n = 0
            for foot in (0, 1):
                planted = np.asarray(contact[:, foot]) | np.asarray(contact[:, foot + 2])
                runs = swing_runs(planted)
                n += len(runs)
                swings += [e - s for s, e in runs]
                if ankle_heights is not None:
                    z = np.asarray(ankle_heights[i])[:, foot]
                    lifts += [float(z[s:e].max() - z[planted].min()) for s, e in runs if planted.any()]
            steps.append(n)
        if len(lengths) < 2:
            raise ValueError(f"GaitStatistics.from_clips needs at least 2 clips, got {len(lengths)}")
        x, y = np.asarray(lengths), np.asarray(steps, dtype=np.float64)
        slope, intercept = np.polyfit(x, y, 1) if np.ptp(x) > 1e-6 else (0.0, float(y.mean()))
        kw = {"steps_intercept": float(intercept), "steps_per_metre": float(slope), "source": source}
        if swings:
            kw["min_swing_frames"] = int(max(3, np.percentile(swings, 5)))
        if lifts:
            kw["lift"] = float(np.median(lifts))
        return cls(**kw)

    def to_dict(self) -> dict:
        return asdict(self)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` of the runs of True in ``mask (T,)`` that start and end inside it."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    runs = list(zip(edges[::2], edges[1::2], strict=True))
    return [(int(s), int(e)) for s, e in runs if s > 0 and e < len(mask)]
