"""Hands on the object, not in it: sampled grasps refined on the procedural body (SAGA's
GraspPose-Opt, on graspgen's body).

:func:`refine_grasps` takes grasp poses as the GraspPoseVAE gives them (143 markers, their
regressed joints and the predicted marker contact probabilities), poses the procedural body of
the given person on them in closed form (:func:`graspgen.fitting.solve_pose`), stands it with
both feet flat on the floor where it stood (the legs by IK, the pelvis lowered where a foot
would be out of reach), and then optimises the joint angles above the pelvis — spine, head,
arms, fingers; the body keeps where it stands — (Adam, all grasps at once) for

* **contact** — the right-hand markers predicted in contact (probability > ``contact_threshold``)
  within ``contact_band`` of the surface (the data's contact labels), and the ``touch`` of them
  closest to it (of all hand markers when none is predicted) at ``contact_offset`` outside it;
* **no penetration** — every right-hand and right-forearm marker and finger joint outside the
  object, the rest of the body ``body_clearance`` away from it;
* **the support** — with a table (or shelf) under the object, every marker ``support_clearance``
  above or away from it;
* **the sample** — markers near the sampled ones and angles near the closed-form pose.

The object's signed distance comes from its surface points and normals
(:func:`graspgen.geometry.surface.smooth_signed_distance`, smooth so the optimiser cannot slip a
marker through between two samples), or from any callable such as a
:class:`graspgen.geometry.GridSDF`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import torch
from torch import Tensor

from graspgen.body.joints import LEG_JOINTS, NUM_JOINTS
from graspgen.body.kinematics import (
    LegTargets,
    flat_foot_rotation,
    heading_vector,
    pose_body,
    reachable_pelvis_height,
)
from graspgen.body.procedural import ProceduralBody
from graspgen.fitting.optim import Adam
from graspgen.fitting.procedural_ik import FIRST_FINGER, ProceduralPose, euler_within_limits, solve_pose
from graspgen.geometry.rotations import euler_to_matrix
from graspgen.geometry.surface import NearestNeighbours, point_spacing, smooth_signed_distance
from graspgen.refine.motion import LEG_REACH, legs_of

__all__ = ["GraspRefinement", "RefinedGrasps", "refine_grasps", "stand_on_floor"]

SignedDistance = Callable[[Tensor], Tensor]


@dataclass
class GraspRefinement:
    """Settings of :func:`refine_grasps` (distances in metres).

    Attributes:
        steps: at most this many Adam steps (0: only the closed-form pose and the feet on the floor).
        min_steps, settle_tolerance: after ``min_steps``, the optimisation stops (checked every 10
            steps) once no right-hand or forearm marker and no finger joint is inside the object,
            the touching markers are (their median) within ``contact_band`` of the surface and the
            batch's loss fell by less than ``settle_tolerance`` (relative) over the last 10 steps:
            what is left is the last millimetres.
        lr: Adam step size of the joint angles.
        contact_threshold: predicted contact probability above which a hand marker is in contact.
        contact_band: how far from the surface a marker in contact may be.
        touch: how many markers in contact must touch the surface.
        contact_offset: where a touching marker sits, outside the surface.
        hand_margin: how far outside the surface every right-hand (and right-forearm) marker must stay.
        body_clearance: how far from the object every non-hand marker must stay.
        marker_weight, angle_weight: pull towards the sampled markers / closed-form angles; the
            markers off the right hand count ``body_weight`` times as much, and the angles of the
            spine, head and left arm 10× as much as the right arm's (100× the fingers'), so the
            grasping arm and hand do the moving.
        body_weight: see ``marker_weight``.
        support_clearance: how far from the support (the table under the object) every marker
            must stay.
        contact_weight, penetration_weight, clearance_weight, support_weight: weights of those terms.
    """

    steps: int = 150
    min_steps: int = 30
    settle_tolerance: float = 0.1
    lr: float = 0.03
    contact_threshold: float = 0.5
    contact_band: float = 0.008
    touch: int = 5
    contact_offset: float = 0.001
    hand_margin: float = 0.0015
    body_clearance: float = 0.02
    marker_weight: float = 300.0
    body_weight: float = 10.0
    angle_weight: float = 0.02
    contact_weight: float = 3e4
    penetration_weight: float = 3e6
    clearance_weight: float = 3e3
    support_clearance: float = 0.005
    support_weight: float = 3e5

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class RefinedGrasps:
    """Grasps on the procedural body.

    Attributes:
        pose: the bodies (:class:`ProceduralPose`, ``M`` of them), legs settled by IK.
        markers: ``(M, 143, 3)``; joints: ``(M, 22, 3)`` world.
        initial_markers: ``(M, 143, 3)`` the closed-form pose before the optimisation.
        contact_markers: ``(M, 143)`` bool, the markers that were pulled onto the surface.
    """

    pose: ProceduralPose
    markers: Tensor
    joints: Tensor
    initial_markers: Tensor
    contact_markers: Tensor


def stand_on_floor(body: ProceduralBody, pose: ProceduralPose) -> tuple[LegTargets, Tensor]:
    """Leg targets that put both feet of ``pose`` flat on the floor where they stand (ankles at
    the body's standing ankle height, the heading kept) and the pelvis ``(B, 3)``, lowered where
    the feet would be out of reach."""
    legs = legs_of(body, pose)
    _, _, height = body.scaled_offsets(pose.betas, len(pose.betas))
    ankle = legs.ankle.clone()
    ankle[..., 2] = 0.08 * height.to(ankle)[:, None]  # the rest pose's ankle height
    yaw = torch.atan2(-legs.rotation[..., 0, 1], legs.rotation[..., 1, 1])
    pelvis = pose.pelvis(body).clone()
    top = reachable_pelvis_height(body, euler_to_matrix(pose.angles[:, 0]), pelvis[:, :2], ankle, pose.betas, LEG_REACH)
    pelvis[:, 2] = torch.minimum(pelvis[:, 2], top)
    return LegTargets(ankle, flat_foot_rotation(yaw), heading_vector(yaw)), pelvis


def _hand_sets(body: ProceduralBody) -> tuple[Tensor, Tensor, Tensor, list[int]]:
    """Right-hand marker indices, the non-hand markers (bool), the right forearm's markers
    (bool; next to the hand, they may touch the object but not enter it) and the right finger
    joints."""
    ms = body.marker_set
    hand = ms.right_hand
    others = torch.ones(len(ms), dtype=torch.bool)
    for group in ("fingers", "palm", "hand"):
        others[ms.groups[group]] = False
    forearm = (body.marker_bones == body.joint_index("right_elbow")) & others
    right_fingers = list(range(FIRST_FINGER + 15, FIRST_FINGER + 30))
    return hand, others & ~forearm, forearm, right_fingers


def refine_grasps(
    body: ProceduralBody,
    markers: Tensor,
    joints: Tensor,
    marker_contact: Tensor,
    object_points: Tensor,
    object_normals: Tensor,
    betas: Tensor,
    settings: GraspRefinement | None = None,
    signed_distance: SignedDistance | None = None,
    support_distance: SignedDistance | None = None,
) -> RefinedGrasps:
    """Refine ``M`` sampled grasps of one object on the procedural body of shape ``betas``.

    Args:
        markers: ``(M, 143, 3)`` sampled grasp markers (world); joints: ``(M, 22, 3)`` their joints.
        marker_contact: ``(M, 143)`` predicted contact probabilities.
        object_points, object_normals: ``(P, 3)`` world.
        betas: ``(4,)`` or ``(M, 4)`` the person.
        signed_distance: ``(..., 3) → (...)`` the object's signed distance (negative inside);
            default: from the points and normals.
        support_distance: ``(..., 3) → (...)`` the signed distance of the support the object
            stands on (world), or ``None``.

    Returns:
        :class:`RefinedGrasps`.
    """
    s = settings or GraspRefinement()
    m = markers.shape[0]
    dt = markers.dtype
    betas = betas.to(markers).expand(m, -1) if betas.dim() == 1 else betas.to(markers)
    # Refined about the object (centroid at x = y = 0, the floor kept): the optimisation then sees
    # the same numbers wherever the scene stands, and the result moves with it.
    origin = object_points.to(markers).mean(0) * torch.tensor([1.0, 1.0, 0.0], dtype=dt, device=markers.device)
    markers, joints = markers - origin, joints - origin
    if signed_distance is not None:
        world_sdf = signed_distance
        signed_distance = lambda x: world_sdf(x + origin)  # noqa: E731
    support_sdf = None
    if support_distance is not None:
        support_sdf = lambda x: support_distance(x + origin)  # noqa: E731
    points = (object_points.to(markers) - origin)[None].expand(m, -1, -1)
    normals = object_normals.to(markers)[None].expand(m, -1, -1)

    sigma = 1.5 * point_spacing(points)
    neighbours = NearestNeighbours(points)  # the markers move little a step: no full search each step

    def sdf(x: Tensor) -> Tensor:
        if signed_distance is not None:
            return signed_distance(x)
        return smooth_signed_distance(x, points, normals, sigma=sigma, neighbours=neighbours(x))

    hand, others, forearm, right_fingers = _hand_sets(body)
    hand, others, forearm = hand.to(markers.device), others.to(markers.device), forearm.to(markers.device)
    with torch.no_grad():
        initial = solve_pose(body, betas, joints, markers)
        legs, pelvis0 = stand_on_floor(body, initial)
        out0, settled, _ = pose_body(body, initial.angles, pelvis0, legs, betas)  # local rotations, legs solved
        d0 = sdf(out0.markers[:, hand])
        p = marker_contact[:, hand].to(markers)
        contact = p > s.contact_threshold
        # the markers that touch: the closest to the surface of those in contact (of all, if none is)
        rank = torch.where(contact | ~contact.any(1, keepdim=True), d0.abs(), torch.full_like(d0, float("inf")))
        touch = torch.zeros_like(contact)
        touch.scatter_(1, rank.topk(min(s.touch, rank.shape[1]), dim=1, largest=False).indices, True)
        contact = contact | touch

    lo, hi = body.angle_limits[..., 0].to(dt), body.angle_limits[..., 1].to(dt)
    # The body stays where it stands (pelvis, heading, legs on the planted feet): only the spine,
    # head, arms and fingers move. So the legs are solved once, and each step is forward kinematics.
    free = torch.ones(body.angle_limits.shape[0], dtype=torch.bool, device=markers.device)
    free[list(LEG_JOINTS) + [0]] = False
    lo, hi = lo[free], hi[free]
    u0 = body.unconstrained_from_angles(initial.angles, margin=1e-3)[:, free]
    u = u0.clone().requires_grad_(True)
    rest = body.rest_pelvis_height(betas, m).to(dt)
    transl = pelvis0 - torch.stack([torch.zeros_like(rest), torch.zeros_like(rest), rest], -1)
    marker_w = torch.where(others | forearm, s.body_weight, 1.0).to(markers)
    angle_w = torch.full((body.angle_limits.shape[0],), 1.0, dtype=dt, device=markers.device)
    angle_w[[body.joint_index(f"right_{n}") for n in ("collar", "shoulder", "elbow", "wrist")]] = 0.1
    angle_w[FIRST_FINGER:] = 0.01
    angle_w = angle_w[free]

    def free_angles() -> Tensor:
        return lo + (hi - lo) * torch.sigmoid(u)

    def posed():
        rotations = settled.clone()
        rotations[:, free] = euler_to_matrix(free_angles())
        return body.forward_rotations(rotations, transl, betas)

    if s.steps > 0:
        opt = Adam([u], lr=s.lr)  # graspgen's: torch.optim would import torch._dynamo (~2 s)
        with torch.enable_grad():
            last = float("inf")
            for step in range(s.steps):
                out = posed()
                d = sdf(torch.cat([out.markers, out.all_joints[:, right_fingers]], 1))
                d_markers, d_fingers = d[:, : out.markers.shape[1]], d[:, out.markers.shape[1] :]
                d_hand = d_markers[:, hand]
                loss = s.marker_weight * (marker_w * (out.markers - markers).square().sum(-1)).mean(-1)
                loss = loss + s.angle_weight * (angle_w[:, None] * (u - u0).square()).sum((-1, -2))
                band = (d_hand.abs() - s.contact_band).clamp_min(0)
                loss = loss + s.contact_weight * (contact * band.square()).sum(-1)
                loss = loss + s.contact_weight * (touch * (d_hand - s.contact_offset).square()).sum(-1)
                inside = torch.cat(
                    [s.hand_margin - d_hand, 0.005 - d_fingers, s.hand_margin - d_markers[:, forearm]], 1
                )
                loss = loss + s.penetration_weight * inside.clamp_min(0).square().sum(-1)
                clear = (s.body_clearance - d_markers[:, others]).clamp_min(0)
                loss = loss + s.clearance_weight * clear.square().sum(-1)
                if support_sdf is not None:
                    off = (s.support_clearance - support_sdf(out.markers)).clamp_min(0)
                    loss = loss + s.support_weight * off.square().sum(-1)
                opt.zero_grad()
                loss.sum().backward()
                opt.step()
                if step % 10 == 0:  # stop once the whole batch has settled (its loss barely moves)
                    total = float(loss.detach().sum())
                    if step >= s.min_steps and total > (1 - s.settle_tolerance) * last:
                        gap = torch.where(touch, d_hand.detach().abs(), torch.nan).nanmedian(-1).values
                        # ... with nothing of the hand in the object and the hand at the surface
                        if float(inside.detach().amax()) < 0.001 and float(gap.amax()) < s.contact_band:
                            break
                    last = total

    with torch.no_grad():
        out = posed()
        angles = euler_within_limits(settled, body.angle_limits.to(dt), clamp=False)  # the legs as solved
        angles[:, free] = free_angles()
        angles[:, 0] = initial.angles[:, 0]
        contact_markers = torch.zeros(m, markers.shape[1], dtype=torch.bool, device=markers.device)
        contact_markers[:, hand] = contact
    return RefinedGrasps(
        pose=ProceduralPose(angles, transl + origin, betas),
        markers=out.markers.detach() + origin,
        joints=out.joints[:, :NUM_JOINTS].detach() + origin,
        initial_markers=out0.markers + origin,
        contact_markers=contact_markers,
    )
