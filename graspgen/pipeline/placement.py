"""Where a grasp goes and which grasps to keep: placement for the start pose, physical ranking,
and the blend that makes a motion end exactly in its grasp (docs/pipeline.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from graspgen.body.markers import load_marker_set
from graspgen.geometry.rotations import rotation_about_z
from graspgen.geometry.surface import marker_to_object_distance
from graspgen.metrics.plausibility import (
    BodyReference,
    foot_height,
    hand_markers,
    markers_in_support,
    non_hand_markers,
    proportion_error,
)

__all__ = [
    "HEIGHT_MARGIN",
    "RankingWeights",
    "turn_to_face",
    "clear_of_support",
    "hand_over_support",
    "step_back_from_support",
    "grasp_scores",
    "blend_into",
    "object_height_warning",
    "soft_standing_body",
    "standing_body_of",
    "standing_pose",
]

SUPPORT_NEAR = 0.10
"""Metres from the support within which a body marker of a grasp counts in the ranking's
``support_near`` (a knee swings about this far forward of where it stands)."""

HEIGHT_MARGIN = 0.15
"""Metres an object's centroid may lie beyond the training grasps' object heights before the
scene is flagged as out of reach (:func:`object_height_warning`)."""


def object_height_warning(
    height: float, height_range: tuple[float, float], margin: float = HEIGHT_MARGIN
) -> str | None:
    """The scene warning for an object centroid at ``height`` (metres, z-up), or ``None`` when it
    is within reach.

    The accepted heights are ``[low − margin, high + margin]`` with ``(low, high)`` the object
    centroid heights of the training grasps (``BodyReference.object_height_range``), and the
    warning quotes exactly that interval (and where it comes from): with the training range
    0.60–1.20 m, 0.45 m passes and 0.44 m warns "outside 0.450–1.350 m".

    >>> object_height_warning(0.45, (0.6, 1.2)) is None
    True
    >>> note = object_height_warning(0.44, (0.6, 1.2))
    >>> note.split(" (")[0]
    'object centroid height 0.440 m is outside 0.450–1.350 m'
    >>> note.split(" (")[1]
    "the training grasps' object heights 0.600–1.200 m ± 0.150 m): out of reach"
    """
    low, high = float(height_range[0]), float(height_range[1])
    lo, hi = low - margin, high + margin
    if lo - 1e-9 <= height <= hi + 1e-9:  # the bounds as printed (to the mm) pass
        return None
    return (
        f"object centroid height {height:.3f} m is outside {lo:.3f}–{hi:.3f} m (the training grasps' object "
        f"heights {low:.3f}–{high:.3f} m ± {margin:.3f} m): out of reach"
    )


def turn_to_face(markers: Tensor, pelvis: Tensor, centre: Tensor, target: Tensor) -> tuple[Tensor, Tensor]:
    """Turn grasps about the vertical axis through ``centre`` so that each body stands on the
    side that faces ``target``: afterwards the horizontal direction centre → pelvis points at
    the target.

    Args:
        markers: ``(M, N, 3)`` world.
        pelvis: ``(M, 3)`` their pelvis positions (world).
        centre: ``(3,)`` the object centroid.
        target: ``(M, 3)`` the start pelvis of each grasp's motion.

    Returns:
        ``(turned markers (M, N, 3), yaw (M,) radians)``.
    """
    have = pelvis[:, :2] - centre[:2]
    want = target[:, :2] - centre[:2]
    yaw = torch.atan2(want[:, 1], want[:, 0]) - torch.atan2(have[:, 1], have[:, 0])
    yaw = torch.where((have.norm(dim=-1) > 1e-6) & (want.norm(dim=-1) > 1e-6), yaw, torch.zeros_like(yaw))
    rot = rotation_about_z(yaw).to(markers)  # (M, 3, 3)
    pivot = centre.to(markers) * torch.tensor([1.0, 1.0, 0.0], dtype=markers.dtype, device=markers.device)
    turned = (markers - pivot) @ rot.transpose(1, 2) + pivot
    return turned, torch.remainder(yaw + math.pi, 2 * math.pi) - math.pi


def clear_of_support(
    markers: Tensor, centre: Tensor, yaw: Tensor, support_distance, step_deg: float = 15.0
) -> tuple[Tensor, Tensor]:
    """Turn grasps further about the vertical axis through ``centre`` until their body is out of
    the support the object stands on: of the turns ``0, ±step, ±2·step, … 180°`` the smallest
    that leaves the fewest markers inside it (:func:`markers_in_support`; ties: the smaller
    turn), so that a body that would stand in the table goes round to a side it can stand at.

    Args:
        markers: ``(M, N, 3)`` placed grasps (world); yaw: ``(M,)`` the turns they already have.
        centre: ``(3,)`` the object centroid; support_distance: ``(..., 3) → (...)``.

    Returns:
        ``(turned markers (M, N, 3), yaw (M,) radians, wrapped to (−π, π])``.
    """
    n = int(round(180.0 / step_deg))
    turns = torch.tensor([0.0] + [sign * k * step_deg for k in range(1, n + 1) for sign in (1, -1)][: 2 * n - 1])
    turns = torch.deg2rad(turns).to(markers)  # (C,) in the order tried
    rot = rotation_about_z(turns)  # (C, 3, 3)
    pivot = centre.to(markers) * torch.tensor([1.0, 1.0, 0.0], dtype=markers.dtype, device=markers.device)
    candidates = torch.einsum("cij,mnj->cmni", rot, markers - pivot) + pivot  # (C, M, N, 3)
    inside = markers_in_support(candidates, support_distance)  # (C, M)
    best = inside.argmin(dim=0)  # argmin takes the first of equals: the smallest turn
    turned = candidates[best, torch.arange(len(markers), device=markers.device)]
    total = yaw.to(markers) + turns[best]
    return turned, torch.remainder(total + math.pi, 2 * math.pi) - math.pi


def step_back_from_support(
    markers: Tensor, pelvis: Tensor, centre: Tensor, support_distance, gap: float = None, max_step: float = 0.15
) -> Tensor:
    """Grasps moved straight back, away from the object, until no body marker off the hands is
    closer than ``gap`` (default :data:`SUPPORT_NEAR`) to the support — at most ``max_step``
    metres: a person stops a hand's breadth from a table's edge, so a knee that swings forward
    in the last step stays out of it. The hand leaves the object by as much; the grasp
    refinement brings it back with the arm.

    Args:
        markers: ``(M, N, 3)`` world; pelvis: ``(M, 3)`` their pelvis; centre: ``(3,)`` the
            object centroid; support_distance: ``(..., 3) → (...)``.

    Returns:
        ``(M, N, 3)``.
    """
    gap = SUPPORT_NEAR if gap is None else gap
    away = (pelvis - centre.to(pelvis))[:, :2]
    away = torch.cat([away / away.norm(dim=-1, keepdim=True).clamp_min(1e-9), torch.zeros_like(away[:, :1])], -1)
    body = non_hand_markers().to(markers.device)
    moved = markers
    for _ in range(4):  # the distance grows about as fast as the step: a few passes settle it
        short = (gap - support_distance(moved[:, body]).amin(-1)).clamp(0, max_step)  # (M,)
        total = ((moved - markers)[:, 0] * away).sum(-1)
        step = torch.minimum(short, max_step - total).clamp_min(0)
        if float(step.amax()) < 1e-4:
            break
        moved = moved + step[:, None, None] * away[:, None]
    return moved


def _hand_and_wrist(side: str, marker_set: str = "f15_p22") -> Tensor:
    """The markers of one hand: its fingers and palm, the back of the hand and the wrist
    (``[RL]IHAND``, ``[RL]OHAND``, ``[RL]THM1``, ``[RL]IWR``, ``[RL]OWR``)."""
    grasping = hand_markers(side, marker_set)  # refuses a side that is not right or left
    ms = load_marker_set(marker_set)
    letter = side[0].upper()
    back = ("IHAND", "OHAND", "THM1", "IWR", "OWR")
    extra = [i for i, n in enumerate(ms.names) if n[0] == letter and n[1:] in back]
    return torch.cat([grasping, torch.tensor(extra, dtype=torch.long)]).unique()


def hand_over_support(
    joints: Tensor,
    markers: Tensor,
    support,
    hand: str = "right",
    margin: float = 0.015,
    smooth: int = 6,
    marker_set: str = "f15_p22",
) -> tuple[Tensor, Tensor]:
    """Generated motions whose grasping hand reaches over the support, not into it: in every
    frame but the last (the grasp, refined clear of it), where a hand marker above the
    support's footprint is less than ``margin`` above its top (but below the grasp's highest
    hand marker), the hand's markers and the wrist are raised by the most any of them lacks,
    the elbow half as much, the lift spread over ``smooth`` frames either side so that it comes
    and goes smoothly.

    Args:
        joints: ``(K, T, 22, 3)`` world; markers: ``(K, T, 143, 3)`` their markers (LiftUp's);
        support: a :class:`graspgen.geometry.support.Support`.

    Returns:
        ``(joints, markers)``, the same shapes.
    """
    idx = _hand_and_wrist(hand, marker_set).to(markers.device)  # refuses a hand that is not right or left
    elbow, wrist = (19, 21) if hand == "right" else (18, 20)
    h = markers[:, :, idx]
    top = support.top_height(h[..., :2].double()).to(markers)  # (K, T, M), -inf off the support
    # never above the grasp's own hand: a shelf's higher boards are not what the hand reaches over
    cap = h[:, -1, :, 2].amax(-1)[:, None, None]
    need = (torch.minimum(top + margin, cap) - h[..., 2]).clamp_min(0)
    need = need.nan_to_num(0.0, posinf=0.0, neginf=0.0).amax(-1)  # (K, T)
    need[:, -1] = 0
    if smooth > 0 and need.shape[1] > 2:
        width = 2 * smooth + 1
        grown = torch.nn.functional.max_pool1d(need[:, None], width, stride=1, padding=smooth)
        kernel = torch.ones(1, 1, width, dtype=need.dtype, device=need.device) / width
        soft = torch.nn.functional.conv1d(torch.nn.functional.pad(grown, (smooth, smooth), mode="replicate"), kernel)
        need = torch.maximum(need, soft[:, 0])
        need[:, -1] = 0
    joints, markers = joints.clone(), markers.clone()
    joints[:, :, wrist, 2] += need
    joints[:, :, elbow, 2] += 0.5 * need
    markers[:, :, idx, 2] += need[..., None]
    return joints, markers


@dataclass
class RankingWeights:
    """The physical score of a grasp is ``Σ term / scale`` (lower is better); ``scale`` is the
    size of a violation that costs 1 (> 0; ``float("inf")`` leaves a term out).

    Attributes:
        hand_gap: metres; the mean unsigned distance of the 3 right-hand markers closest to
            the object surface (0 when the hand touches it).
        penetration: metres; the sum over all markers of how deep they are inside the object.
        hand_depth: metres; how deep the deepest right-hand marker is inside the object.
        body_inside: per non-hand marker more than 5 mm inside the object.
        foot_gap: metres; |lowest foot marker − the reference's standing foot height|.
        below_floor: per marker below z = −1 cm.
        support_inside: per marker inside the support (the table the object stands on; more
            than 1 mm, :func:`graspgen.metrics.plausibility.markers_in_support`).
        support_near: per non-hand marker closer to the support than :data:`SUPPORT_NEAR`.
        proportions: the largest bone-length deviation (relative; to 20 cm for short bones) or
            relative shoulder-width deviation from the reference body.
    """

    hand_gap: float = 0.01
    penetration: float = 0.01
    hand_depth: float = 0.005
    body_inside: float = 1.0
    foot_gap: float = 0.02
    below_floor: float = 1.0
    support_inside: float = 1.0
    support_near: float = 10.0
    proportions: float = 0.10

    def __post_init__(self) -> None:
        # a zero scale would make a clean grasp 0/0 = nan and rank it last; inf drops a term
        for name, value in vars(self).items():
            if not float(value) > 0:
                raise ValueError(
                    f"RankingWeights.{name} must be a scale > 0 (float('inf') leaves the term out), got {value!r}"
                )


def grasp_scores(
    markers: Tensor,
    joints: Tensor,
    object_points: Tensor,
    object_normals: Tensor,
    reference: BodyReference,
    weights: RankingWeights | None = None,
    marker_set: str = "f15_p22",
    hand: str = "right",
    support_distance=None,
) -> dict[str, Tensor]:
    """Physical terms and the total ranking score of ``M`` grasps (see :class:`RankingWeights`).

    Args:
        markers: ``(M, 143, 3)`` world; joints: ``(M, 22, 3)`` their regressed joints.
        object_points, object_normals: ``(P, 3)`` world.
        reference: proportions and foot height to compare with.
        hand: the grasping hand, ``"right"`` or ``"left"``.
        support_distance: the support's signed distance ``(..., 3) → (...)``, or ``None``.

    Returns:
        ``{"score", "hand_gap", "penetration", "hand_depth", "body_inside", "foot_gap",
        "below_floor", "proportions"}`` and, with a support, ``"support_inside"`` and
        ``"support_near"``, each ``(M,)``.
    """
    w = weights or RankingWeights()
    grasping = hand_markers(hand, marker_set)
    m = len(markers)
    d = marker_to_object_distance(
        markers, object_points.to(markers).expand(m, -1, -1), object_normals.to(markers).expand(m, -1, -1)
    )
    hand = d[:, grasping].abs()
    hand_gap = hand.topk(min(3, hand.shape[1]), dim=1, largest=False).values.mean(dim=1)
    penetration = (-d).clamp_min(0).sum(dim=1)
    depth = (-d[:, grasping]).clamp_min(0).amax(dim=1)
    body_inside = (d[:, non_hand_markers(marker_set).to(d.device)] < -0.005).sum(dim=1).to(markers.dtype)
    foot_gap = (foot_height(markers, marker_set) - reference.foot_height).abs()
    below_floor = (markers[..., 2] < -0.01).sum(dim=1).to(markers.dtype)
    proportions = torch.maximum(*proportion_error(joints, reference))
    terms = {
        "hand_gap": hand_gap,
        "penetration": penetration,
        "hand_depth": depth,
        "body_inside": body_inside,
        "foot_gap": foot_gap,
        "below_floor": below_floor,
        "proportions": proportions,
    }
    if support_distance is not None:
        terms["support_inside"] = markers_in_support(markers, support_distance).to(markers.dtype)
        # legs swing forward as the body steps in: a body that stands back from the edge keeps them out
        body = markers[:, non_hand_markers(marker_set).to(markers.device)]
        terms["support_near"] = markers_in_support(body, support_distance, margin=-SUPPORT_NEAR).to(markers.dtype)
    terms["score"] = sum(v / getattr(w, k) for k, v in terms.items())
    return terms


def blend_into(markers: Tensor, target: Tensor, frames: int, at: str = "end") -> Tensor:
    """Move a marker motion smoothly onto a given pose at its last (or first) frame.

    The offset ``target − markers[:, -1]`` is added with the smoothstep weight
    ``s(u) = 3u² − 2u³``, ``u`` rising from 0 to 1 over the last ``frames`` frames — the
    motion's own frame-to-frame movement is kept and the final frame equals ``target``
    exactly, with no jump. ``at="start"`` does the same at frame 0.

    Args:
        markers: ``(K, T, N, 3)``.
        target: ``(K, N, 3)``.
        frames: blend length (≥ 1; clipped to ``T − 1``).

    Returns:
        ``(K, T, N, 3)``.
    """
    if at not in ("end", "start"):
        raise ValueError(f"at must be 'end' or 'start', got {at!r}")
    t = markers.shape[1]
    frames = max(1, min(int(frames), t - 1))
    u = ((torch.arange(t, dtype=markers.dtype, device=markers.device) - (t - 1 - frames)) / frames).clamp(0, 1)
    if at == "start":
        u = u.flip(0)
    s = u * u * (3 - 2 * u)
    edge = markers[:, -1] if at == "end" else markers[:, 0]
    out = markers + s[None, :, None, None] * (target - edge)[:, None]
    # exact at the edge frame (no float round-off)
    if at == "end":
        return torch.cat([out[:, :-1], target[:, None]], dim=1)
    return torch.cat([target[:, None], out[:, 1:]], dim=1)


def soft_standing_body() -> tuple[Tensor, Tensor]:
    """The built-in procedural body's relaxed standing pose, knees soft (a leg locked straight is
    the leg IK's singular point, and nobody stands like that), feet on the floor where the rest
    pose has them; canonical ``(joints (22, 3), markers (143, 3))``."""
    from graspgen.body.procedural import ProceduralBody

    body = ProceduralBody()
    angles = body.neutral_angles(1)
    for side in ("left", "right"):
        for joint, angle in (("hip", 0.1), ("knee", -0.2), ("ankle", 0.1)):
            angles[:, body.joint_index(f"{side}_{joint}"), 0] = angle
    rest, out = body.forward_angles(body.neutral_angles(1)), body.forward_angles(angles)
    drop = (rest.joints[0, 7, 2] - out.joints[0, 7, 2]).item()  # keep the ankles where they were
    shift = out.joints[0, 0] * torch.tensor([1.0, 1.0, 0.0]) - torch.tensor([0.0, 0.0, drop])
    return out.joints[0] - shift, out.markers[0] - shift


def standing_body_of(clips) -> tuple[Tensor, Tensor]:
    """The first frame of the first training clip of a motion cache (a
    :class:`graspgen.data.cache.MotionCache`), canonical (pelvis at x = y = 0, facing +y): a
    bundle's standing body, the start pose :meth:`GraspPipeline.standing_start` places."""
    import numpy as np

    from graspgen.geometry.frames import canonicalize_motion

    clip = next(q for q in clips.sequences if q["split"] == "train")
    joints = torch.from_numpy(np.array(clips.joints[clip["start"]]))[None, None]
    markers = torch.from_numpy(np.array(clips.markers[clip["start"]]))[None, None]
    canon, transform = canonicalize_motion(joints)
    return canon[0, 0], transform.apply(markers)[0, 0]


def standing_pose(
    centre: Tensor, distance: float = 1.0, angle_deg: float = 0.0, body: tuple[Tensor, Tensor] | None = None
) -> tuple[Tensor, Tensor]:
    """A standing body placed ``distance`` metres (horizontally) from ``centre`` at the angle
    ``angle_deg`` (counter-clockwise from +x), facing it.

    Args:
        centre: ``(3,)`` the object centroid (world).
        body: canonical ``(joints (22, 3), markers (143, 3))`` of a standing body (pelvis at
            x = y = 0, facing +y, feet on the floor); :func:`soft_standing_body` when omitted.

    Returns:
        ``(joints (22, 3), markers (143, 3))`` world.
    """
    if distance <= 0:
        raise ValueError(f"start distance must be > 0 metres, got {distance}")
    if body is None:
        body = soft_standing_body()
    joints, markers = body
    a = math.radians(angle_deg)
    place = torch.tensor([math.cos(a), math.sin(a)], dtype=torch.float32) * distance
    heading = math.atan2(-place[1].item(), -place[0].item())  # towards the object
    rot = rotation_about_z(torch.tensor([heading - math.pi / 2]))[0].to(joints)
    offset = torch.cat([centre[:2].to(joints) + place.to(joints), torch.zeros(1, dtype=joints.dtype)])
    return joints @ rot.T + offset, markers @ rot.T + offset
