"""One body from start to grasp: a generated joint motion carried by the procedural body, with
planted feet.

:func:`compose_motion` turns the joints of a generated motion (and, when there are any, its
lifted markers) into the motion of one procedural body whose shape every frame shares:

1. every frame is posed in closed form onto the generated joints and markers
   (:func:`graspgen.fitting.solve_pose`; the joints place the bones, the markers set the twists
   the joints leave free), the fingers eased from the start hand to the grasp hand;
2. the first and last frames are blended onto the given start and end poses (angles and pelvis,
   smoothstep over ``blend_frames``), so the motion starts in the start pose and ends in the
   grasp exactly;
3. footsteps are planned (:func:`graspgen.refine.steps.plan_steps`) and the legs are solved by
   two-bone IK onto them, the pelvis lowered where a foot would be out of reach.

Bone lengths are constant by construction, a planted foot does not move, and the markers are
the body's own.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor

from graspgen.body.gait import GaitStatistics, ease_window, smoothstep
from graspgen.body.joints import NUM_JOINTS
from graspgen.body.kinematics import (
    LEGS,
    LegTargets,
    flat_foot_rotation,
    heading_vector,
    pose_body,
    reachable_pelvis_height,
)
from graspgen.body.procedural import ProceduralBody
from graspgen.fitting.procedural_ik import FIRST_FINGER, ProceduralPose, euler_within_limits, fit_betas, solve_pose
from graspgen.geometry.rotations import axis_angle_to_matrix, euler_to_matrix, matrix_to_axis_angle
from graspgen.refine.steps import StepPlan, plan_steps

__all__ = ["BodyMotion", "compose_motion", "legs_of", "person_poses", "settle_pose"]

ANKLES = (7, 8)
#: Weight of a generated joint against one generated marker in the pose of a frame: the joints
#: place the bones, the markers turn them where the joints leave a twist free.
JOINT_WEIGHT = 10.0
#: The pelvis is lowered where a leg would have to stretch beyond this fraction of its length (the
#: leg IK's own limit is 0.999).
LEG_REACH = 0.995


@dataclass
class BodyMotion:
    """K motions of the procedural body.

    Attributes:
        angles: ``(K, T, 52, 3)`` Euler angles; transl: ``(K, T, 3)``; betas: ``(K, 4)``.
        joints: ``(K, T, 22, 3)``; markers: ``(K, T, 143, 3)`` (the body's own, world).
        planted: ``(K, T, 2)`` bool, the left / right foot does not move.
        plans: the footsteps of each motion.
    """

    angles: Tensor
    transl: Tensor
    betas: Tensor
    joints: Tensor
    markers: Tensor
    planted: Tensor
    plans: list[StepPlan] = field(default_factory=list)

    def pose(self, k: int, frame: int) -> ProceduralPose:
        """The pose of motion ``k`` at ``frame`` (a batch of one)."""
        return ProceduralPose(self.angles[k, frame][None], self.transl[k, frame][None], self.betas[k][None])


def _foot_yaw(rotation: Tensor) -> Tensor:
    """``(..., 3, 3)`` ankle rotations → ``(...)`` headings of the feet (0 = facing +y)."""
    return torch.atan2(-rotation[..., 0, 1], rotation[..., 1, 1])


@dataclass
class _Legs:
    """Where the legs of bodies are: ankles ``(B, 2, 3)``, ankle rotations ``(B, 2, 3, 3)``,
    kneecap directions ``(B, 2, 3)``."""

    ankle: Tensor
    rotation: Tensor
    knee: Tensor


def legs_of(body: ProceduralBody, pose: ProceduralPose) -> _Legs:
    """The feet and knees of posed bodies (what :func:`pose_body` needs to reproduce their legs)."""
    out = pose.forward(body)
    ankle = out.joints[:, list(ANKLES)]
    rotation = out.rotations[:, list(ANKLES)]
    knee = []
    for hip, kn, an, _ in LEGS.values():
        mid = 0.5 * (out.joints[:, hip] + out.joints[:, an])
        knee.append(torch.nn.functional.normalize(out.joints[:, kn] - mid, dim=-1))
    knee = torch.stack(knee, 1)
    # A straight leg has no kneecap direction of its own: the foot's forward.
    fwd = rotation[..., :, 1]
    straight = (out.joints[:, [4, 5]] - 0.5 * (out.joints[:, [1, 2]] + ankle)).norm(dim=-1, keepdim=True) < 1e-3
    return _Legs(ankle, rotation, torch.where(straight, fwd, knee))


def settle_pose(body: ProceduralBody, pose: ProceduralPose) -> ProceduralPose:
    """``pose`` with its legs re-solved by the leg IK onto its own feet and knees: the form in
    which :func:`compose_motion` can reproduce it exactly at a motion's first or last frame."""
    legs = legs_of(body, pose)
    pelvis = pose.pelvis(body)
    out, rot, _ = pose_body(body, pose.angles, pelvis, LegTargets(legs.ankle, legs.rotation, legs.knee), pose.betas)
    angles = euler_within_limits(rot, body.angle_limits.to(rot.dtype), clamp=False)
    angles[:, 0] = pose.angles[:, 0]
    return ProceduralPose(angles, pose.transl, pose.betas)


def person_poses(
    body: ProceduralBody,
    start_joints: Tensor,
    start_markers: Tensor | None,
    end_joints: Tensor,
    end_markers: Tensor | None,
) -> tuple[ProceduralPose, ProceduralPose]:
    """One person in two given poses: the shape fitted to the start joints ``(B, 22, 3)``
    (:func:`fit_betas`), both poses solved onto their joints and markers ``(B, 143, 3)`` with it.
    For the start and end of :func:`compose_motion` when both ends are given poses."""
    betas = fit_betas(start_joints, body)
    return solve_pose(body, betas, start_joints, start_markers), solve_pose(body, betas, end_joints, end_markers)


def _blend_weights(t: int, frames: int, dtype, device) -> tuple[Tensor, Tensor]:
    """``(T,)`` smoothstep weights that are 1 at the first / last frame and 0 beyond ``frames``."""
    frames = max(1, min(int(frames), t - 1))
    i = torch.arange(t, dtype=dtype, device=device)
    start = (1 - i / frames).clamp(0, 1)
    end = ((i - (t - 1 - frames)) / frames).clamp(0, 1)
    return start * start * (3 - 2 * start), end * end * (3 - 2 * end)


def _wrap(x: Tensor) -> Tensor:
    return torch.remainder(x + torch.pi, 2 * torch.pi) - torch.pi


def compose_motion(
    body: ProceduralBody,
    joints: Tensor,
    start: ProceduralPose,
    end: ProceduralPose,
    markers: Tensor | None = None,
    gait: GaitStatistics | None = None,
    blend_frames: int = 10,
    first_foot: list[int | None] | None = None,
) -> BodyMotion:
    """The body motion of ``K`` generated joint motions.

    Args:
        joints: ``(K, T, 22, 3)`` generated world joints (frame 0 near ``start``, frame T−1 near ``end``).
        start, end: :class:`ProceduralPose` of ``K`` bodies (or one, shared): the first and last
            frames; both must have the same ``betas`` (one person).
        markers: ``(K, T, 143, 3)`` generated markers (e.g. LiftUp's) that fix what the joints
            leave open (twists, the hands' orientation), or ``None``.
        gait: the training data's stepping (:class:`GaitStatistics`).
        blend_frames: frames over which the generated motion is blended onto the start and end poses.
        first_foot: per motion the foot that steps first (0 left, 1 right) or ``None`` (chosen
            from the motion, :func:`plan_steps`).

    Returns:
        :class:`BodyMotion`.
    """
    if joints.dim() != 4 or joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must be (K, T, {NUM_JOINTS}, 3), got {tuple(joints.shape)}")
    k, t = joints.shape[:2]
    dt, dev = joints.dtype, joints.device

    def per_motion(pose: ProceduralPose) -> ProceduralPose:
        if len(pose.angles) == k:
            return pose
        if len(pose.angles) != 1:
            raise ValueError(f"start/end poses must be 1 or K = {k} bodies, got {len(pose.angles)}")
        return ProceduralPose(*(x.expand(k, *x.shape[1:]) for x in (pose.angles, pose.transl, pose.betas)))

    start, end = per_motion(start), per_motion(end)
    if not torch.allclose(start.betas, end.betas, atol=1e-5):
        raise ValueError("start and end poses must share betas (one person from start to grasp)")
    start, end = settle_pose(body, start), settle_pose(body, end)
    betas = start.betas.to(dt)
    frames = np.arange(t, dtype=np.float64)

    # 1. every frame posed onto the generated joints (and markers); fingers eased to the grasp
    ease = torch.from_numpy(ease_window(frames, 0.4 * (t - 1), t - 1)).to(dt)
    fingers = start.angles[:, None, FIRST_FINGER:] + ease[None, :, None, None] * (
        end.angles[:, None, FIRST_FINGER:] - start.angles[:, None, FIRST_FINGER:]
    )
    flat = solve_pose(
        body,
        betas.repeat_interleave(t, 0),
        joints.reshape(k * t, NUM_JOINTS, 3),
        None if markers is None else markers.reshape(k * t, -1, 3),
        fingers.reshape(k * t, -1, 3),
        joint_weight=JOINT_WEIGHT,
    )
    angles = flat.angles.reshape(k, t, -1, 3).clone()
    pelvis = flat.pelvis(body).reshape(k, t, 3)
    # the heading unwrapped over time, so that blends and steps never jump by 2π
    angles[..., 0, 2] = torch.from_numpy(np.unwrap(angles[..., 0, 2].cpu().numpy(), axis=1)).to(angles)

    # 2. blended onto the start and end poses
    w_start, w_end = _blend_weights(t, blend_frames, dt, dev)
    d_start = start.angles - angles[:, 0]
    d_end = end.angles - angles[:, -1]
    d_start[:, 0, 2], d_end[:, 0, 2] = _wrap(d_start[:, 0, 2]), _wrap(d_end[:, 0, 2])
    angles = angles + w_start[None, :, None, None] * d_start[:, None] + w_end[None, :, None, None] * d_end[:, None]
    p_start, p_end = start.pelvis(body), end.pelvis(body)
    pelvis = pelvis + w_start[None, :, None] * (p_start - pelvis[:, 0])[:, None]
    pelvis = pelvis + w_end[None, :, None] * (p_end - pelvis[:, -1])[:, None]

    # 3. footsteps and leg IK
    legs_start, legs_end = legs_of(body, start), legs_of(body, end)
    plans, ankles, rotations, knees, planted = [], [], [], [], []
    for i in range(k):
        plan = plan_steps(
            pelvis[i, :, :2].cpu().double().numpy(),
            angles[i, :, 0, 2].cpu().double().numpy(),
            legs_start.ankle[i].cpu().double().numpy(),
            _foot_yaw(legs_start.rotation[i]).cpu().double().numpy(),
            legs_end.ankle[i].cpu().double().numpy(),
            _foot_yaw(legs_end.rotation[i]).cpu().double().numpy(),
            generated_ankles=joints[i, :, list(ANKLES)].cpu().double().numpy(),
            gait=gait,
            first_foot=None if first_foot is None else first_foot[i],
        )
        plans.append(plan)
        a, r, kn = _leg_targets(plan, legs_start, legs_end, i, dt, dev)
        ankles.append(a)
        rotations.append(r)
        knees.append(kn)
        planted.append(torch.from_numpy(plan.feet.planted))
    ankles, rotations, knees = torch.stack(ankles), torch.stack(rotations), torch.stack(knees)
    zmax = reachable_pelvis_height(
        body,
        euler_to_matrix(angles[:, :, 0]).reshape(k * t, 3, 3),
        pelvis[..., :2].reshape(k * t, 2),
        ankles.reshape(k * t, 2, 3),
        betas.repeat_interleave(t, 0),
        LEG_REACH,
    ).reshape(k, t)
    # lowered where a foot would be out of reach — except at the given first and last frames,
    # whose legs reach their feet by construction
    lower = (pelvis[..., 2] - zmax).clamp_min(0)
    lower[:, 0] = lower[:, -1] = 0
    pelvis = pelvis.clone()
    pelvis[..., 2] = pelvis[..., 2] - lower
    legs = LegTargets(ankles.reshape(k * t, 2, 3), rotations.reshape(k * t, 2, 3, 3), knees.reshape(k * t, 2, 3))
    out, rot, _ = pose_body(
        body, angles.reshape(k * t, -1, 3), pelvis.reshape(k * t, 3), legs, betas.repeat_interleave(t, 0)
    )
    final = euler_within_limits(rot, body.angle_limits.to(rot.dtype), clamp=False).reshape(k, t, -1, 3)
    final[..., 0, :] = angles[..., 0, :]  # keep the unwrapped heading
    rest = body.rest_pelvis_height(betas, k).to(dt)
    transl = pelvis - torch.stack([torch.zeros_like(rest), torch.zeros_like(rest), rest], -1)[:, None]
    return BodyMotion(
        angles=final,
        transl=transl,
        betas=betas,
        joints=out.joints.reshape(k, t, NUM_JOINTS, 3),
        markers=out.markers.reshape(k, t, -1, 3),
        planted=torch.stack(planted).to(dev),
        plans=plans,
    )


def _leg_targets(plan: StepPlan, start: _Legs, end: _Legs, i: int, dt, dev) -> tuple[Tensor, Tensor, Tensor]:
    """Per-frame ankle positions ``(T, 2, 3)``, ankle rotations ``(T, 2, 3, 3)`` and kneecap
    directions ``(T, 2, 3)`` of motion ``i``: the plan's, with the start (end) pose's own foot
    tilt and knee eased out over each foot's first swing (in over its last)."""
    feet = plan.feet
    t = feet.ankle.shape[0]
    yaw = torch.from_numpy(feet.yaw).to(dt)
    flat = flat_foot_rotation(yaw, torch.from_numpy(feet.pitch).to(dt))  # (T, 2, 3, 3)
    heading = heading_vector(yaw)
    w_start = np.zeros((t, 2))
    w_end = np.zeros((t, 2))
    frames = np.arange(t, dtype=np.float64)
    for f in range(2):
        swings = [(s, e) for foot, s, e, _, _ in plan.steps if foot == f]
        if swings:
            w_start[:, f] = 1 - ease_window(frames, swings[0][0], swings[0][1])
            w_end[:, f] = ease_window(frames, swings[-1][0], swings[-1][1])
        else:  # a foot that never swings turns from its start to its end over the whole motion
            u = smoothstep(frames / max(t - 1, 1))
            w_start[:, f], w_end[:, f] = 1 - u, u
    ws = torch.from_numpy(w_start).to(dt)[..., None]
    we = torch.from_numpy(w_end).to(dt)[..., None]
    tilt_start = matrix_to_axis_angle(
        flat_foot_rotation(_foot_yaw(start.rotation[i])).transpose(-1, -2) @ start.rotation[i]
    )
    tilt_end = matrix_to_axis_angle(flat_foot_rotation(_foot_yaw(end.rotation[i])).transpose(-1, -2) @ end.rotation[i])
    tilt = axis_angle_to_matrix(ws * tilt_start.to(dt)[None] + we * tilt_end.to(dt)[None])
    rotation = flat @ tilt
    knee = ws * start.knee[i].to(dt)[None] + we * end.knee[i].to(dt)[None] + (1 - ws - we).clamp_min(0) * heading
    knee = torch.nn.functional.normalize(knee, dim=-1)
    return torch.from_numpy(feet.ankle).to(dt).to(dev), rotation.to(dev), knee.to(dev)
