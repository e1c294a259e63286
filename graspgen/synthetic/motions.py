"""Synthetic pretraining motions for the procedural body, at 30 fps.

Kinds: walking at varied speeds with turns, reaching to random targets, bending, squatting, arm
gestures and idle sway. Feet follow a footstep plan and the legs are solved by IK, so a
planted foot does not move at all; upper-body angles are clamped to the joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from graspgen.body.gait import (
    FootPlan,
    ease_window,
    max_pelvis_height,
    plan_footsteps,
    smoothstep,
)
from graspgen.body.kinematics import (
    LegTargets,
    flat_foot_rotation,
    heading_vector,
    pose_body,
)
from graspgen.body.procedural import ProceduralBody
from graspgen.synthetic.gait import arm_angles

__all__ = ["MOTION_KINDS", "MotionSample", "Choreography", "generate_motion", "render_choreography", "neutral_variant"]

MOTION_KINDS: tuple[str, ...] = ("walk", "reach", "bend", "squat", "gesture", "idle")
FPS = 30.0
_HIP_HALF_WIDTH = 0.085


@dataclass
class Choreography:
    """Everything that defines a sequence before kinematics.

    Attributes:
        angles: ``(T, 52, 3)`` Euler angles (joint 0: pelvis orientation; legs are overwritten by IK).
        pelvis: ``(T, 3)`` world pelvis positions.
        feet: the footstep plan.
        betas: ``(4,)`` body shape.
    """

    angles: np.ndarray
    pelvis: np.ndarray
    feet: FootPlan
    betas: np.ndarray


@dataclass
class MotionSample:
    """A rendered sequence.

    Attributes:
        joints: ``(T, 22, 3)``; markers: ``(T, 143, 3)``; angles: ``(T, 52, 3)`` all joint angles
        (legs from IK); planted: ``(T, 2)`` planted feet (left, right); reach: ``(T, 2)``.
    """

    joints: np.ndarray
    markers: np.ndarray
    angles: np.ndarray
    planted: np.ndarray
    reach: np.ndarray
    kind: str = ""


def render_choreography(body: ProceduralBody, ch: Choreography, kind: str = "") -> MotionSample:
    """Kinematics of a choreography (legs by IK, pelvis lowered where the feet would be out of reach)."""
    from graspgen.geometry.rotations import matrix_to_euler

    t = ch.angles.shape[0]
    angles = torch.from_numpy(ch.angles).float()
    angles = torch.cat([angles[:, :1], body.clamp_angles(angles)[:, 1:]], dim=1)
    pelvis = ch.pelvis.copy()
    zmax = max_pelvis_height(body, ch.angles[:, 0], pelvis[:, :2], ch.feet.ankle, ch.betas)
    pelvis[:, 2] = np.minimum(pelvis[:, 2], zmax)
    yaw = torch.from_numpy(ch.feet.yaw).float()
    legs = LegTargets(
        ankle=torch.from_numpy(ch.feet.ankle).float(),
        foot_rotation=flat_foot_rotation(yaw, torch.from_numpy(ch.feet.pitch).float()),
        knee_direction=heading_vector(yaw),
    )
    betas = torch.from_numpy(ch.betas).float()[None].expand(t, -1)
    with torch.no_grad():
        out, rot, reach = pose_body(body, angles, torch.from_numpy(pelvis).float(), legs, betas)
        all_angles = matrix_to_euler(rot)
    return MotionSample(
        joints=out.joints.numpy(),
        markers=out.markers.numpy(),
        angles=all_angles.numpy(),
        planted=ch.feet.planted,
        reach=reach.numpy(),
        kind=kind,
    )


def neutral_variant(body: ProceduralBody, rng: np.random.Generator) -> np.ndarray:
    """``(52, 3)`` a randomised relaxed standing pose (arm hang, elbow bend, head, spine)."""
    a = body.neutral.double().numpy().copy()
    j = body.joint_index
    for side, sgn in (("right", 1.0), ("left", -1.0)):
        out = rng.uniform(0.05, 0.3)
        fwd = rng.uniform(-0.1, 0.25)
        a[j(f"{side}_shoulder")] = arm_angles(np.array([sgn * out, fwd, -1.0]), np.array([0.0, 1.0, 0.3]), side)
        a[j(f"{side}_elbow"), 2] = sgn * rng.uniform(0.1, 0.6)
    for name in ("spine1", "spine2", "spine3", "neck", "head"):
        a[j(name)] += rng.normal(0, 0.04, 3)
    return a


def _stand(rng: np.random.Generator, t: int, body: ProceduralBody, betas: np.ndarray):
    """Common start: a random spot and heading, feet under the hips, the neutral variant."""
    origin = rng.uniform(-2.0, 2.0, 2)
    yaw0 = rng.uniform(-np.pi, np.pi)
    angles = np.repeat(neutral_variant(body, rng)[None], t, 0)
    angles[:, 0, 2] = yaw0
    pelvis_h = float(body.rest_pelvis_height(torch.from_numpy(betas).float()[None])[0]) - 0.01
    right = np.array([np.cos(yaw0), np.sin(yaw0), 0.0])
    ankle_h = 0.08 * (1 + 0.05 * betas[0])
    start = np.stack(
        [np.r_[origin, ankle_h] - _HIP_HALF_WIDTH * right, np.r_[origin, ankle_h] + _HIP_HALF_WIDTH * right]
    )
    return origin, yaw0, angles, pelvis_h, start


def _walk(body: ProceduralBody, rng: np.random.Generator, betas: np.ndarray) -> Choreography:
    duration = rng.uniform(4.0, 7.0)
    t = int(duration * FPS)
    origin, yaw0, angles, pelvis_h, start = _stand(rng, t, body, betas)
    time = np.arange(t) / FPS
    v_target = rng.uniform(0.5, 1.6)
    ramp = ease_window(time, 0.2, 1.2) * (1 - ease_window(time, duration - 1.6, duration - 0.6))
    speed = v_target * ramp
    omega = np.zeros(t)
    k = 1.0
    while k < duration:
        seg = rng.uniform(1.2, 2.5)
        omega[(time >= k) & (time < k + seg)] = rng.uniform(-0.8, 0.8)
        k += seg
    omega = np.convolve(omega, np.ones(9) / 9, mode="same") * (speed > 0.05)
    yaw = yaw0 + np.cumsum(omega) / FPS
    heading = np.stack([-np.sin(yaw), np.cos(yaw)], -1)
    path = origin + np.cumsum(speed[:, None] * heading, 0) / FPS
    right = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(t)], -1)
    # Step timing from the cadence of the target speed.
    cycle = float(np.clip(1.25 - 0.3 * v_target, 0.8, 1.15)) * FPS
    half, swing = cycle / 2, 0.72 * cycle / 2
    moving = np.nonzero(speed > 0.05)[0]
    steps = []
    if len(moving):
        first = int(rng.integers(2))
        s, k = float(moving[0]), 0
        last_move = int(moving[-1])
        while s < last_move and s + swing < t - 1:
            foot = (first + k) % 2
            look = int(min(t - 1, s + swing + 0.25 * cycle))
            target = np.r_[path[look], start[foot, 2]] + (2 * foot - 1) * _HIP_HALF_WIDTH * right[look]
            steps.append((foot, int(round(s)), int(round(s + swing)), target, yaw[look]))
            s += half
            k += 1
        # Two closing steps bring the feet side by side under the final pelvis.
        for _ in range(2):
            foot = (first + k) % 2
            target = np.r_[path[-1], start[foot, 2]] + (2 * foot - 1) * _HIP_HALF_WIDTH * right[-1]
            steps.append((foot, int(round(s)), int(round(s + swing)), target, yaw[-1]))
            s += half
            k += 1
    feet = plan_footsteps(t, start, np.array([yaw0, yaw0]), steps, lift=rng.uniform(0.05, 0.09))
    # Pelvis: on the path, bobbing twice per cycle, swaying towards the stance foot.
    phase = 2 * np.pi * time * FPS / cycle
    pelvis = np.zeros((t, 3))
    mid = feet.ankle[:, :, :2].mean(1)
    pelvis[:, :2] = 0.5 * path + 0.5 * mid
    sway = 0.02 * np.sin(phase) * ramp
    pelvis[:, :2] += sway[:, None] * right[:, :2]
    pelvis[:, 2] = pelvis_h - 0.02 * ramp - 0.012 * np.cos(2 * phase) * ramp
    angles[:, 0, 2] = yaw
    angles[:, 0, 0] = -0.06 * speed  # lean into the walk
    angles[:, 0, 1] = 0.03 * np.sin(phase) * ramp
    angles[:, 3, 2] = -0.12 * np.sin(phase) * ramp  # counter-rotate the torso
    swing_amp = 0.35 * speed / 1.6 + 0.05
    j = body.joint_index
    for side, sgn in (("right", 1.0), ("left", -1.0)):
        fwd = (-sgn * swing_amp * np.sin(phase) * ramp)[:, None]
        direction = np.concatenate([np.full((t, 1), sgn * 0.15), np.tan(fwd), -np.ones((t, 1))], -1)
        angles[:, j(f"{side}_shoulder")] = arm_angles(direction, np.array([0.0, 1.0, 0.3]), side)
        angles[:, j(f"{side}_elbow"), 2] = sgn * (0.25 + 0.3 * speed / 1.6 + 0.15 * np.maximum(0, -fwd[:, 0] * sgn))
    angles[:, j("head"), 2] += 0.3 * omega
    return Choreography(angles, pelvis, feet, betas)


def _planted(t: int, start: np.ndarray, yaw0: float) -> FootPlan:
    return plan_footsteps(t, start, np.array([yaw0, yaw0]), [])


def _reach(body: ProceduralBody, rng: np.random.Generator, betas: np.ndarray) -> Choreography:
    t = int(rng.uniform(3.0, 5.0) * FPS)
    origin, yaw0, angles, pelvis_h, start = _stand(rng, t, body, betas)
    pelvis = np.repeat(np.r_[origin, pelvis_h][None], t, 0)
    f = heading_vector(torch.tensor(yaw0)).numpy()
    frames = np.arange(t)
    j = body.joint_index
    n_reach = int(rng.integers(1, 3))
    span = t / n_reach
    for r in range(n_reach):
        s0 = r * span + rng.uniform(5, 15)
        s1 = s0 + rng.uniform(20, 35)
        s2 = s1 + rng.uniform(5, 20)
        s3 = min(s2 + rng.uniform(20, 35), (r + 1) * span - 1)
        w = ease_window(frames, s0, s1) * (1 - ease_window(frames, s2, s3))
        side = "right" if rng.random() < 0.6 else "left"
        sgn = 1.0 if side == "right" else -1.0
        az = rng.uniform(-0.5, 1.2)  # towards the reaching side
        el = rng.uniform(-0.9, 0.7)
        direction = np.array([sgn * np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)])
        target = arm_angles(direction, np.array([-sgn * 0.3, 0.2, 1.0]), side)
        sh = j(f"{side}_shoulder")
        angles[:, sh] = (1 - w[:, None]) * angles[:, sh] + w[:, None] * target
        angles[:, j(f"{side}_elbow"), 2] = (1 - w) * angles[:, j(f"{side}_elbow"), 2] + w * sgn * rng.uniform(0.0, 1.0)
        angles[:, j(f"{side}_wrist"), 1] += w * rng.uniform(-0.4, 0.4)
        lean, twist = rng.uniform(0.0, 0.35), rng.uniform(-0.3, 0.3) * sgn
        for name in ("spine1", "spine2", "spine3"):
            angles[:, j(name), 0] -= w * lean / 3
            angles[:, j(name), 2] += w * twist / 3
        angles[:, j("head"), 0] -= w * 0.5 * max(0.0, -el)
        pelvis[:, :2] -= (w * 0.06 * lean)[:, None] * f[:2]
        pelvis[:, 2] -= w * rng.uniform(0.0, 0.08) * (el < 0)
    return Choreography(angles, pelvis, _planted(t, start, yaw0), betas)


def _bend_or_squat(body: ProceduralBody, rng: np.random.Generator, betas: np.ndarray, squat: bool) -> Choreography:
    t = int(rng.uniform(3.0, 5.0) * FPS)
    origin, yaw0, angles, pelvis_h, start = _stand(rng, t, body, betas)
    frames = np.arange(t)
    s0 = rng.uniform(5, 20)
    s1 = s0 + rng.uniform(25, 40)
    s2 = s1 + rng.uniform(5, 25)
    s3 = min(s2 + rng.uniform(25, 40), t - 5)
    w = ease_window(frames, s0, s1) * (1 - ease_window(frames, s2, s3))
    f = heading_vector(torch.tensor(yaw0)).numpy()
    pelvis = np.repeat(np.r_[origin, pelvis_h][None], t, 0)
    j = body.joint_index
    if squat:
        depth = rng.uniform(0.2, 0.42)
        pelvis[:, 2] -= w * depth
        pelvis[:, :2] -= (w * depth * 0.35)[:, None] * f[:2]
        angles[:, 0, 0] -= w * depth * 1.2  # torso leans forward over the knees
        for side, sgn in (("right", 1.0), ("left", -1.0)):
            sh = j(f"{side}_shoulder")
            target = arm_angles(np.array([sgn * 0.2, 1.0, rng.uniform(-0.3, 0.1)]), np.array([-sgn, 0.0, 0.5]), side)
            angles[:, sh] = (1 - w[:, None]) * angles[:, sh] + w[:, None] * target
    else:
        lean = rng.uniform(0.3, 0.9)
        angles[:, 0, 0] -= w * lean
        for name in ("spine1", "spine2", "spine3"):
            angles[:, j(name), 0] -= w * rng.uniform(0.1, 0.25)
        pelvis[:, :2] -= (w * 0.1 * lean)[:, None] * f[:2]
        pelvis[:, 2] -= w * 0.05 * lean
        angles[:, j("neck"), 0] += w * 0.3
    return Choreography(angles, pelvis, _planted(t, start, yaw0), betas)


def _gesture(body: ProceduralBody, rng: np.random.Generator, betas: np.ndarray) -> Choreography:
    t = int(rng.uniform(3.0, 5.0) * FPS)
    origin, yaw0, angles, pelvis_h, start = _stand(rng, t, body, betas)
    pelvis = np.repeat(np.r_[origin, pelvis_h][None], t, 0)
    frames = np.arange(t)
    w = ease_window(frames, 5, 25) * (1 - ease_window(frames, t - 30, t - 8))
    j = body.joint_index
    freq = rng.uniform(1.0, 2.5) / FPS
    style = rng.integers(3)
    sides = (
        [("right", 1.0), ("left", -1.0)] if style == 2 else [("right", 1.0) if rng.random() < 0.6 else ("left", -1.0)]
    )
    for side, sgn in sides:
        osc = np.sin(2 * np.pi * freq * frames + rng.uniform(0, 2 * np.pi))
        if style == 0:  # wave: arm up, forearm swinging
            direction = np.array([sgn * 0.9, 0.2, 0.5])
            angles[:, j(f"{side}_elbow"), 2] = (1 - w) * angles[:, j(f"{side}_elbow"), 2] + w * sgn * (1.2 + 0.4 * osc)
        else:  # beats / arm circles in front of the body
            direction = np.stack([np.full(t, sgn * 0.4), 0.8 + 0.3 * osc, 0.2 * np.cos(2 * np.pi * freq * frames)], -1)
            angles[:, j(f"{side}_elbow"), 2] = (1 - w) * angles[:, j(f"{side}_elbow"), 2] + w * sgn * (0.6 + 0.3 * osc)
        target = arm_angles(np.broadcast_to(direction, (t, 3)), np.array([-sgn * 0.2, 0.3, 1.0]), side)
        sh = j(f"{side}_shoulder")
        angles[:, sh] = (1 - w[:, None]) * angles[:, sh] + w[:, None] * target
    angles[:, j("head"), 2] += 0.2 * np.sin(2 * np.pi * frames / t) * w
    return Choreography(angles, pelvis, _planted(t, start, yaw0), betas)


def _idle(body: ProceduralBody, rng: np.random.Generator, betas: np.ndarray) -> Choreography:
    t = int(rng.uniform(3.0, 6.0) * FPS)
    origin, yaw0, angles, pelvis_h, start = _stand(rng, t, body, betas)
    frames = np.arange(t) / FPS
    right = np.array([np.cos(yaw0), np.sin(yaw0)])
    f = np.array([-np.sin(yaw0), np.cos(yaw0)])
    lat = rng.uniform(0.015, 0.04) * np.sin(2 * np.pi * rng.uniform(0.15, 0.4) * frames + rng.uniform(0, 6))
    ap = rng.uniform(0.005, 0.02) * np.sin(2 * np.pi * rng.uniform(0.1, 0.3) * frames + rng.uniform(0, 6))
    pelvis = np.repeat(np.r_[origin, pelvis_h - 0.01][None], t, 0)
    pelvis[:, :2] += lat[:, None] * right + ap[:, None] * f
    j = body.joint_index
    angles[:, 0, 1] += 2.0 * lat
    angles[:, j("spine2"), 1] -= 2.0 * lat
    angles[:, j("head"), 2] += rng.uniform(-0.5, 0.5) * smoothstep(frames / frames[-1])
    angles[:, j("neck"), 0] += 0.1 * np.sin(2 * np.pi * 0.2 * frames)
    return Choreography(angles, pelvis, _planted(t, start, yaw0), betas)


def generate_motion(body: ProceduralBody, kind: str, rng: np.random.Generator, betas: np.ndarray) -> MotionSample:
    """One pretraining sequence of ``kind`` (see :data:`MOTION_KINDS`) for a body of shape ``betas (4,)``."""
    if kind == "walk":
        ch = _walk(body, rng, betas)
    elif kind == "reach":
        ch = _reach(body, rng, betas)
    elif kind in ("bend", "squat"):
        ch = _bend_or_squat(body, rng, betas, squat=kind == "squat")
    elif kind == "gesture":
        ch = _gesture(body, rng, betas)
    elif kind == "idle":
        ch = _idle(body, rng, betas)
    else:
        raise KeyError(f"unknown motion kind {kind!r}; known: {list(MOTION_KINDS)}")
    return render_choreography(body, ch, kind)
