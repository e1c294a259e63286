"""Approach motions: 61 frames (2 s) from a start pose 0.5–1.5 m away to a given grasp pose.

The body walks with planted feet (footstep plan + leg IK) towards the grasp stance, turning to
face the object, while the upper body moves from a relaxed start pose to the grasp pose by
eased joint-angle interpolation (so the hand travels on an arc, not a straight line). The last
frame is the grasp pose itself: the same angles, pelvis and feet, through the same kinematics.
"""

from __future__ import annotations

import numpy as np
import torch

from graspgen.body.gait import ease_window, plan_footsteps, smoothstep
from graspgen.body.procedural import ProceduralBody
from graspgen.synthetic.motions import (
    Choreography,
    MotionSample,
    neutral_variant,
    render_choreography,
)

__all__ = ["CLIP_FRAMES", "GraspPose", "approach_motion", "render_grasp_pose"]

CLIP_FRAMES = 61
_HIP_HALF_WIDTH = 0.085

from dataclasses import dataclass  # noqa: E402


@dataclass
class GraspPose:
    """The parameters that reproduce a grasp pose with :func:`render_choreography`.

    Attributes:
        angles: ``(52, 3)``; pelvis: ``(3,)``; ankles: ``(2, 3)``; foot_yaw: ``(2,)``; betas: ``(4,)``.
    """

    angles: np.ndarray
    pelvis: np.ndarray
    ankles: np.ndarray
    foot_yaw: np.ndarray
    betas: np.ndarray


def _static_choreography(g: GraspPose, frames: int = 1) -> Choreography:
    feet = plan_footsteps(frames, g.ankles, g.foot_yaw, [])
    return Choreography(np.repeat(g.angles[None], frames, 0), np.repeat(g.pelvis[None], frames, 0), feet, g.betas)


def render_grasp_pose(body: ProceduralBody, g: GraspPose) -> MotionSample:
    """The grasp pose as a one-frame sample (exactly what the approach motion ends with)."""
    ch = _static_choreography(g)
    # The pelvis of a grasp is final: no reach clamp (the optimiser already kept the legs in reach).
    return _render_exact(body, ch)


def _render_exact(body: ProceduralBody, ch: Choreography) -> MotionSample:
    from graspgen.body.kinematics import (
        LegTargets,
        flat_foot_rotation,
        heading_vector,
        pose_body,
    )

    t = ch.angles.shape[0]
    yaw = torch.from_numpy(ch.feet.yaw).float()
    legs = LegTargets(
        torch.from_numpy(ch.feet.ankle).float(),
        flat_foot_rotation(yaw, torch.from_numpy(ch.feet.pitch).float()),
        heading_vector(yaw),
    )
    with torch.no_grad():
        out, _, reach = pose_body(
            body,
            torch.from_numpy(ch.angles).float(),
            torch.from_numpy(ch.pelvis).float(),
            legs,
            torch.from_numpy(ch.betas).float()[None].expand(t, -1),
        )
    return MotionSample(out.joints.numpy(), out.markers.numpy(), ch.angles, ch.feet.planted, reach.numpy(), "grasp")


def _unwrap(a: float, ref: float) -> float:
    return ref + (a - ref + np.pi) % (2 * np.pi) - np.pi


def approach_motion(
    body: ProceduralBody, grasp: GraspPose, object_xy: np.ndarray, rng: np.random.Generator
) -> tuple[MotionSample, dict]:
    """A 61-frame approach ending at ``grasp``.

    Args:
        grasp: the final pose.
        object_xy: ``(2,)`` the object's position on the floor plane (the start pose faces it ± 30°).
        rng: randomness (start distance and direction, timing, start pose).

    Returns:
        The sample and a dict of the sampled settings (``distance``, ``facing_error``, ...).
    """
    t = CLIP_FRAMES
    frames = np.arange(t, dtype=np.float64)
    g = grasp
    end_xy = g.pelvis[:2]
    end_yaw = float(g.angles[0, 2])
    # Start 0.5–1.5 m from the object (at least 0.15 m behind the grasp stance), coming from
    # within ±40° of the grasp heading.
    come_from = end_yaw + rng.uniform(-0.7, 0.7)  # direction of travel
    travel = np.array([-np.sin(come_from), np.cos(come_from)])
    stance = float(np.linalg.norm(end_xy - object_xy))
    distance = max(rng.uniform(0.5, 1.5), stance + 0.15)
    start_xy = object_xy - distance * travel
    walk = float(np.linalg.norm(end_xy - start_xy))
    to_obj = object_xy - start_xy
    facing_error = rng.uniform(-np.radians(30), np.radians(30))
    start_yaw = float(np.arctan2(-to_obj[0], to_obj[1])) + facing_error
    end_yaw_u = _unwrap(end_yaw, start_yaw)

    walk_end = rng.uniform(38, 50)
    reach_start = rng.uniform(18, 30)
    s_walk = smoothstep(frames / walk_end)
    path = start_xy + s_walk[:, None] * (end_xy - start_xy)
    yaw = start_yaw + smoothstep(frames / (walk_end + 4)) * (end_yaw_u - start_yaw)

    # Feet: start side by side under the start pelvis, end exactly at the grasp stance.
    start_right = np.array([np.cos(start_yaw), np.sin(start_yaw)])
    ankle_h = float(g.ankles[:, 2].mean())
    start_ankles = np.stack(
        [
            np.r_[start_xy - _HIP_HALF_WIDTH * start_right, ankle_h],
            np.r_[start_xy + _HIP_HALF_WIDTH * start_right, ankle_h],
        ]
    )
    n_steps = int(np.clip(np.ceil(walk / 0.55) + 1, 2, 4))
    interval = (walk_end - 2.0) / n_steps
    swing = 0.85 * interval if n_steps > 2 else 0.7 * interval
    first = int(rng.integers(2))
    steps = []
    for k in range(n_steps):
        foot = (first + k) % 2
        s = 2.0 + k * interval
        e = s + swing
        final = k >= n_steps - 2
        if final:
            target, tyaw = g.ankles[foot], float(g.foot_yaw[foot])
        else:
            look = int(min(t - 1, e + 0.5 * interval))
            right = np.array([np.cos(yaw[look]), np.sin(yaw[look])])
            target, tyaw = np.r_[path[look] + (2 * foot - 1) * _HIP_HALF_WIDTH * right, ankle_h], float(yaw[look])
        steps.append((foot, int(round(s)), int(round(e)), target, tyaw))
    feet = plan_footsteps(t, start_ankles, np.array([start_yaw, start_yaw]), steps, lift=rng.uniform(0.04, 0.08))

    # Upper body: relaxed start pose → grasp pose, eased, plus a little arm swing while walking.
    start_angles = neutral_variant(body, rng)
    w = ease_window(frames, reach_start, t - 1)
    angles = (1 - w)[:, None, None] * start_angles[None] + w[:, None, None] * g.angles[None]
    swing_w = (1 - w) * np.sin(np.pi * np.clip(frames / walk_end, 0, 1))
    phase = np.pi * np.clip(frames - 2.0, 0, None) / interval
    j = body.joint_index
    angles[:, j("right_shoulder"), 2] += 0.25 * swing_w * np.sin(phase)
    angles[:, j("left_shoulder"), 2] += 0.25 * swing_w * np.sin(phase)
    angles[:, 0, 0] = (1 - w) * 0.0 + w * g.angles[0, 0]
    angles[:, 0, 1] = w * g.angles[0, 1]
    angles[:, 0, 2] = yaw * (1 - w) + w * end_yaw_u
    angles[-1] = g.angles
    pelvis = np.zeros((t, 3))
    pelvis[:, :2] = path
    stand_h = float(body.rest_pelvis_height(torch.from_numpy(g.betas).float()[None])[0]) - 0.015
    bob = 0.012 * np.abs(np.sin(phase)) * (frames < walk_end)
    pelvis[:, 2] = (1 - w) * (stand_h - bob) + w * g.pelvis[2]
    ch = Choreography(angles, pelvis, feet, g.betas)
    sample = render_choreography(body, ch, "approach")
    # The last frame is the grasp pose itself (same kinematics as render_grasp_pose).
    final = render_grasp_pose(body, g)
    sample.joints[-1] = final.joints[0]
    sample.markers[-1] = final.markers[0]
    info = {
        "distance": float(distance),
        "walk": walk,
        "facing_error_deg": float(np.degrees(facing_error)),
        "num_steps": n_steps,
    }
    return sample, info
