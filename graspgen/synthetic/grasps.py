"""Synthetic right-hand grasps by batched, differentiable optimisation of the procedural body.

Scene: an object on a table (top at 0.6–1.2 m) in front of a standing body. For each attempt a
target point on the object's outer surface is picked (ray cast from a random approach direction)
and the body is optimised (Adam, CPU) in two phases:

1. *reach*: palm centre onto the target with the palm facing the surface (−normal), a natural
   pose prior, the legs solved by IK so the feet stay flat and fixed on the floor;
2. *close*: every finger is pulled until its closest marker touches the surface, while a
   signed-distance penalty keeps every marker out of the object, the table and the body clear of
   the object.

Acceptance is checked against the extracted object **mesh** (exact signed distance), not the
analytic function used in the optimisation: thumb and at least two other fingers in contact
(a marker closer than :data:`MARKER_CONTACT_THRESHOLD`), and no marker deeper than
:data:`MAX_PENETRATION` inside the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from graspgen.body.kinematics import (
    LegTargets,
    flat_foot_rotation,
    heading_vector,
    pose_body,
)
from graspgen.body.procedural import ProceduralBody, capsule_distance
from graspgen.geometry.rotations import rotation_about_z
from graspgen.synthetic.gait import arm_angles
from graspgen.synthetic.objects import SyntheticObject

__all__ = [
    "MARKER_CONTACT_THRESHOLD",
    "OBJECT_CONTACT_THRESHOLD",
    "MAX_PENETRATION",
    "GraspScene",
    "GraspResult",
    "optimise_grasps",
    "finger_marker_groups",
    "evaluate_contacts",
]

MARKER_CONTACT_THRESHOLD = 0.01  # a marker touches the object when |signed distance| < 1 cm
OBJECT_CONTACT_THRESHOLD = 0.005  # an object point touches the hand when within 5 mm of the hand's capsule skin
MAX_PENETRATION = 0.005
_TABLE_THICKNESS = 0.04
_HIP_HALF_WIDTH = 0.085
_FINGER_CODES = {"index": "IDX", "middle": "MID", "ring": "RNG", "pinky": "PNK"}
_HOLLOW = {"mug", "bowl", "wineglass"}
_LOW = {"toothpaste", "binoculars"}


def finger_marker_groups(body: ProceduralBody, side: str = "R") -> dict[str, list[int]]:
    """Marker indices of each finger of one hand (``"R"`` or ``"L"``): thumb = THM1–4."""
    ms = body.marker_set
    groups = {f: [ms.index(f"{side}{c}{k}") for k in (1, 2, 3)] for f, c in _FINGER_CODES.items()}
    groups["thumb"] = [ms.index(f"{side}THM{k}") for k in (1, 2, 3, 4)]
    return groups


@dataclass
class GraspScene:
    """Placement of one attempt (world frame).

    Attributes:
        object_index: which object (index into the object list).
        object_yaw: rotation of the object about z; object_transl: ``(3,)`` (z = table height).
        body_yaw: the body's heading; pelvis: ``(3,)`` initial pelvis; ankles: ``(2, 3)`` feet.
        target: ``(3,)`` palm target on the surface (world); normal: ``(3,)`` outward normal there.
        finger_dir: ``(3,)`` preferred finger direction (⟂ normal).
        table: ``(2, 3)`` the table-top box corners (world).
        betas: ``(4,)``.
    """

    object_index: int
    object_yaw: float
    object_transl: np.ndarray
    body_yaw: float
    pelvis: np.ndarray
    ankles: np.ndarray
    target: np.ndarray
    normal: np.ndarray
    finger_dir: np.ndarray
    table: np.ndarray
    betas: np.ndarray


@dataclass
class GraspResult:
    """Optimised attempts (B of them).

    Attributes:
        angles: ``(B, 52, 3)`` all joint angles (legs from IK); pelvis: ``(B, 3)``;
        joints: ``(B, 22, 3)``; markers: ``(B, 143, 3)``; ankles: ``(B, 2, 3)``; foot_yaw: ``(B, 2)``;
        knee_dir: ``(B, 2, 3)`` final kneecap directions; all_joints ``(B, 52, 3)``; rotations ``(B, 52, 3, 3)``;
        reach: ``(B, 2)`` hip–ankle distance over leg length (≥ 0.999: the foot could not be reached).
    """

    angles: np.ndarray
    pelvis: np.ndarray
    joints: np.ndarray
    markers: np.ndarray
    ankles: np.ndarray
    foot_yaw: np.ndarray
    knee_dir: np.ndarray
    all_joints: np.ndarray
    rotations: np.ndarray
    reach: np.ndarray


def _world_sdf(obj: SyntheticObject, yaw: Tensor, transl: Tensor, points: Tensor) -> Tensor:
    """Object SDF of world points ``(B, P, 3)`` for per-attempt poses ``yaw (B,)``, ``transl (B, 3)``."""
    rot = rotation_about_z(yaw)  # (B, 3, 3)
    local = (points - transl[:, None]) @ rot  # Rᵀ (x − t) in row form
    return obj.sdf(local)


def _raycast(obj: SyntheticObject, origin: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """First hit of a ray with the object's surface (sphere tracing the analytic SDF), object frame."""
    o = torch.tensor(origin, dtype=torch.float64)
    d = torch.tensor(direction / np.linalg.norm(direction), dtype=torch.float64)
    t = 0.0
    for _ in range(200):
        p = o + t * d
        dist = float(obj.sdf(p[None])[0])
        if dist < 2e-4:
            q = p.clone().requires_grad_(True)
            obj.sdf(q[None]).sum().backward()
            n = q.grad.numpy()
            return p.numpy(), n / max(np.linalg.norm(n), 1e-9)
        t += max(dist, 5e-4)
        if t > 2.0:
            return None
    return None


def sample_scene(
    obj: SyntheticObject, object_index: int, rng: np.random.Generator, body: ProceduralBody, betas: np.ndarray
) -> GraspScene | None:
    """A random placement of body, table and object, and a palm target; ``None`` if the ray missed."""
    height = rng.uniform(0.6, 1.2)
    object_yaw = rng.uniform(-np.pi, np.pi)
    body_yaw = rng.uniform(-np.pi, np.pi)
    lo, hi = obj.bounds
    center = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2])
    radius = float(np.linalg.norm(hi[:2] - lo[:2]) / 2 - 0.01)
    # Approach direction in the body's frame (x right, y forward): from the near-right side.
    az = rng.uniform(np.radians(25), np.radians(100))
    if obj.kind in _LOW:
        el = rng.uniform(np.radians(45), np.radians(80))
    elif obj.kind in _HOLLOW:
        el = rng.uniform(np.radians(-10), np.radians(20))
    else:
        el = rng.uniform(np.radians(-10), np.radians(60))
    u_body = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    rb = rotation_about_z(torch.tensor([body_yaw], dtype=torch.float64))[0].numpy()
    ro = rotation_about_z(torch.tensor([object_yaw], dtype=torch.float64))[0].numpy()
    u_world = rb @ u_body
    u_obj = ro.T @ u_world
    hit = _raycast(obj, center + 0.6 * u_obj, -u_obj)
    if hit is None:
        return None
    p_obj, n_obj = hit
    if p_obj[2] < 0.012:  # too close to the table for the fingers
        return None
    transl = np.array([0.0, 0.0, height])
    target = ro @ p_obj + transl
    normal = ro @ n_obj
    forward = rb @ np.array([0.0, 1.0, 0.0])
    right = rb @ np.array([1.0, 0.0, 0.0])
    # Fingers wrap around horizontally for side grasps, point forward for top grasps.
    up = np.array([0.0, 0.0, 1.0])
    side_dir = np.cross(up, normal)
    if np.linalg.norm(side_dir) < 0.3:
        fd = forward - forward.dot(normal) * normal
    else:
        fd = side_dir
        if fd.dot(forward) < 0:
            fd = -fd
    roll = rng.uniform(-0.4, 0.4)
    fd = fd / np.linalg.norm(fd)
    fd = np.cos(roll) * fd + np.sin(roll) * np.cross(normal, fd)
    dist = rng.uniform(0.28, 0.4) + radius
    lateral = rng.uniform(0.12, 0.22)
    pelvis_xy = transl[:2] - dist * forward[:2] - lateral * right[:2]
    pelvis = np.r_[pelvis_xy, float(body.rest_pelvis_height(torch.from_numpy(betas).float()[None])[0])]
    ankle_h = 0.08 * (1 + 0.05 * betas[0])
    stance = rng.uniform(0.0, 0.12)  # one foot a little ahead
    ankles = np.stack(
        [
            np.r_[pelvis_xy - _HIP_HALF_WIDTH * right[:2] + stance * forward[:2], ankle_h],
            np.r_[pelvis_xy + _HIP_HALF_WIDTH * right[:2] - stance * forward[:2] * rng.random(), ankle_h],
        ]
    )
    # The table top: starts just in front of the object's near side, reaches away from the body.
    near = transl[:2] - (radius + rng.uniform(0.03, 0.08)) * forward[:2]
    corners_body = np.array([[-0.5, 0.0], [0.5, 0.7]])
    # An axis-aligned box in the body frame; stored in body-frame coordinates relative to `near`.
    table = np.array(
        [
            [corners_body[0, 0], corners_body[0, 1], height - _TABLE_THICKNESS],
            [corners_body[1, 0], corners_body[1, 1], height],
        ]
    )
    table = np.concatenate([table, np.r_[near, 0.0][None]], 0)  # row 2: table origin (world xy)
    return GraspScene(object_index, object_yaw, transl, body_yaw, pelvis, ankles, target, normal, fd, table, betas)


def _table_sdf(points: Tensor, table: Tensor, body_yaw: Tensor) -> Tensor:
    """Signed distance to the table top box (defined in the body frame around the table origin)."""
    rot = rotation_about_z(body_yaw)
    origin = table[:, 2]
    local = (points - origin[:, None]) @ rot
    lo, hi = table[:, 0], table[:, 1]
    center = (lo + hi) / 2
    half = (hi - lo) / 2
    q = (local - center[:, None]).abs() - half[:, None]
    return q.clamp_min(0).norm(dim=-1) + q.max(dim=-1).values.clamp_max(0)


def optimise_grasps(
    body: ProceduralBody,
    objects: list[SyntheticObject],
    scenes: list[GraspScene],
    steps: tuple[int, int] = (60, 90),
    lr: float = 0.05,
    on_step=None,
) -> GraspResult:
    """Optimise a batch of grasp attempts (any mix of objects) together.

    Args:
        objects: the object list that ``scene.object_index`` points into.
        scenes: B attempts from :func:`sample_scene`.
        steps: Adam steps of the reach and close phases.
        on_step: called with no argument after every step (progress bars).

    Returns:
        :class:`GraspResult` of all attempts (accept them with :func:`evaluate_contacts`).
    """
    b = len(scenes)
    f32 = torch.float32
    ms = body.marker_set
    j = body.joint_index

    def stack(attr):
        return torch.tensor(np.stack([getattr(s, attr) for s in scenes]), dtype=f32)

    obj_idx = np.array([s.object_index for s in scenes])
    obj_yaw, obj_t = stack("object_yaw"), stack("object_transl")
    body_yaw, betas = stack("body_yaw"), stack("betas")
    target, normal, finger_dir = stack("target"), stack("normal"), stack("finger_dir")
    table = stack("table")
    ankles = stack("ankles")
    foot_yaw = body_yaw[:, None].expand(b, 2)
    legs = LegTargets(ankles, flat_foot_rotation(foot_yaw), heading_vector(foot_yaw))

    # Initial pose: neutral, heading to the object, the right arm pointing at the target.
    init = body.neutral_angles(b).double().numpy()
    init[:, 0, 2] = body_yaw.numpy()
    rb = rotation_about_z(body_yaw.double()).numpy()
    with torch.no_grad():
        out0, _, _ = pose_body(body, torch.from_numpy(init).float(), stack("pelvis"), legs, betas)
    shoulder = out0.joints[:, j("right_shoulder")].double().numpy()
    to_target = np.einsum("bji,bj->bi", rb, target.double().numpy() - shoulder)  # body frame
    init[:, j("right_shoulder")] = arm_angles(to_target, np.array([-0.5, 0.0, 1.0]), "right")
    init[:, j("right_elbow"), 2] = 0.3
    for finger in ("index", "middle", "ring", "pinky"):
        init[:, j(f"right_{finger}1"), 1] = 0.1
    init[:, j("right_thumb1")] = (-0.5, 0.3, -0.2)
    init_t = torch.from_numpy(init).float()
    u = body.unconstrained_from_angles(init_t, margin=0.02).clone().requires_grad_(True)
    yaw_delta = torch.zeros(b, requires_grad=True)
    pelvis = stack("pelvis").clone().requires_grad_(True)
    opt = torch.optim.Adam([{"params": [u, yaw_delta], "lr": lr}, {"params": [pelvis], "lr": 0.01}])

    neutral = body.neutral_angles(b)
    prior_w = torch.full((52,), 0.05)
    prior_w[[j(n) for n in ("spine1", "spine2", "spine3", "neck", "head")]] = 0.5
    prior_w[[j(f"left_{n}") for n in ("collar", "shoulder", "elbow", "wrist")]] = 0.3
    prior_w[[j(f"right_{n}") for n in ("shoulder", "elbow")]] = 0.01
    prior_w[j("right_wrist")] = 0.05
    prior_w[22:37] = 0.05  # left hand stays relaxed
    prior_w[37:] = 0.002  # right fingers are free to close
    prior_w[0] = 0.0
    prior_w[list(range(1, 12))] = 0.0  # legs come from IK

    right_palm = ms.groups["right_palm"]
    right_hand = ms.groups["right_hand"]
    hand_set = set(ms.groups["right_hand"].tolist()) | set(ms.groups["left_hand"].tolist())
    hand_set |= {ms.index(n) for n in ("RIWR", "ROWR", "RIHAND", "ROHAND", "RTHM1")}
    others = torch.tensor([i for i in range(len(ms)) if i not in hand_set])
    fingers = finger_marker_groups(body)
    finger_w = {"thumb": 3.0, "index": 2.0, "middle": 2.0, "ring": 1.0, "pinky": 0.7}
    objects_used = sorted(set(obj_idx.tolist()))
    masks = {o: torch.from_numpy(obj_idx == o) for o in objects_used}
    hand_joints = [j("right_wrist")] + list(range(37, 52))

    def sdf_all(points: Tensor) -> Tensor:
        out = torch.zeros(points.shape[:2], dtype=points.dtype)
        for o in objects_used:
            m = masks[o]
            out = out.index_put((m.nonzero()[:, 0],), _world_sdf(objects[o], obj_yaw[m], obj_t[m], points[m]))
        return out

    total = steps[0] + steps[1]
    for it in range(total):
        closing = it >= steps[0]
        angles = body.angles_from_unconstrained(u)
        root = torch.cat([torch.zeros(b, 1, 2), (body_yaw + yaw_delta)[:, None, None]], dim=-1)
        angles = torch.cat([root, angles[:, 1:]], dim=1)
        out, rot, reach = pose_body(body, angles, pelvis, legs, betas)
        mk = out.markers
        g_wrist = out.rotations[:, j("right_wrist")]
        palm_normal = -g_wrist[..., 2]
        finger_axis = g_wrist[..., 0]
        palm_c = mk[:, right_palm].mean(1)
        loss = 3.0 * (1 + (palm_normal * normal).sum(-1)) + 0.5 * (1 - (finger_axis * finger_dir).sum(-1))
        loss = loss + (prior_w[None, :, None] * (angles - neutral) ** 2).sum((1, 2))
        loss = loss + 1e5 * torch.relu(reach - 0.975).pow(2).sum(-1)
        # Pelvis stays above the feet's support and at a plausible height.
        loss = loss + 5.0 * (pelvis[:, :2] - ankles[:, :, :2].mean(1)).pow(2).sum(-1)
        # One SDF pass for the markers and (while closing) the finger-bone points.
        n_mk = mk.shape[1]
        query = torch.cat([mk, _hand_points(out.all_joints, hand_joints)], 1) if closing else mk
        d_all = sdf_all(query)
        d = d_all[:, :n_mk]
        d_table = _table_sdf(mk, table, body_yaw)
        loss = loss + 1e3 * torch.relu(0.04 - d[:, others]).pow(2).sum(-1)
        loss = loss + 1e3 * torch.relu(0.04 - d_table[:, others]).pow(2).sum(-1)
        loss = loss + 1e4 * torch.relu(0.004 - d_table[:, right_hand]).pow(2).sum(-1)
        if not closing:
            loss = loss + 1e3 * (palm_c - (target + 0.012 * normal)).pow(2).sum(-1)
            loss = loss + 1e4 * torch.relu(0.003 - d[:, right_hand]).pow(2).sum(-1)
        else:
            loss = loss + 2e2 * (palm_c - (target + 0.008 * normal)).pow(2).sum(-1)
            near = torch.topk(d[:, right_palm], 4, dim=1, largest=False).values
            loss = loss + 5e3 * torch.relu(near - 0.003).pow(2).sum(-1)
            for name, idx in fingers.items():
                closest = d[:, idx].min(dim=1).values
                loss = loss + finger_w[name] * 3e3 * torch.relu(closest - 0.002).pow(2)
                # All pads of the finger are drawn in too, so fingers wrap instead of poking.
                loss = loss + finger_w[name] * 3e2 * torch.relu(d[:, idx] - 0.003).pow(2).sum(-1)
            loss = loss + 3e5 * torch.relu(0.0015 - d[:, right_hand]).pow(2).sum(-1)
            # The finger capsules (between markers) must stay out of the object too.
            loss = loss + 3e5 * torch.relu(-d_all[:, n_mk:]).pow(2).sum(-1)
        opt.zero_grad()
        loss.sum().backward()
        opt.step()
        if on_step is not None:
            on_step()

    with torch.no_grad():
        angles = body.angles_from_unconstrained(u)
        root = torch.cat([torch.zeros(b, 1, 2), (body_yaw + yaw_delta)[:, None, None]], dim=-1)
        angles = torch.cat([root, angles[:, 1:]], dim=1)
        out, rot, reach = pose_body(body, angles, pelvis, legs, betas)
        from graspgen.geometry.rotations import matrix_to_euler

        all_angles = matrix_to_euler(rot)
        knee = out.all_joints[:, [4, 5]] - (out.all_joints[:, [1, 2]] + out.all_joints[:, [7, 8]]) / 2
    return GraspResult(
        angles=all_angles.double().numpy(),
        pelvis=pelvis.detach().double().numpy(),
        joints=out.joints.numpy(),
        markers=out.markers.numpy(),
        ankles=ankles.numpy(),
        foot_yaw=foot_yaw.numpy(),
        knee_dir=torch.nn.functional.normalize(knee, dim=-1).numpy(),
        all_joints=out.all_joints.numpy(),
        rotations=out.rotations.numpy(),
        reach=reach.numpy(),
    )


def _hand_points(all_joints: Tensor, hand_joints: list[int]) -> Tensor:
    """Points along the finger bones (mid-segments) for the penetration term, ``(B, M, 3)``."""
    from graspgen.body.procedural import ALL_JOINT_PARENTS

    children = [c for c in hand_joints[1:]]
    parents = [ALL_JOINT_PARENTS[c] for c in children]
    a, c = all_joints[:, parents], all_joints[:, children]
    return torch.cat([0.5 * (a + c), c], dim=1)


def evaluate_contacts(
    body: ProceduralBody,
    markers: np.ndarray,
    marker_sdf: np.ndarray,
    all_joints: np.ndarray,
    rotations: np.ndarray,
    betas: np.ndarray,
    object_points_world: np.ndarray,
) -> dict[str, np.ndarray]:
    """Contact labels and the acceptance test of grasps.

    Args:
        markers: ``(B, 143, 3)``; marker_sdf: ``(B, 143)`` signed distance of each marker to the
            object mesh; all_joints ``(B, 52, 3)``, rotations ``(B, 52, 3, 3)``, betas ``(B, 4)``
            of the posed bodies; object_points_world: ``(B, P, 3)`` the object's surface samples.

    Returns:
        ``marker_contact (B, 143)`` bool, ``object_contact (B, P)`` bool, ``fingers_in_contact
        (B, 5)`` bool (thumb, index, middle, ring, pinky), ``penetration (B,)`` the deepest marker
        depth (m, ≥ 0) and ``accepted (B,)`` bool.
    """
    marker_contact = np.abs(marker_sdf) < MARKER_CONTACT_THRESHOLD
    groups = finger_marker_groups(body)
    order = ("thumb", "index", "middle", "ring", "pinky")
    fingers = np.stack([marker_contact[:, groups[f]].any(1) for f in order], 1)
    penetration = np.maximum(0.0, -marker_sdf.min(1))
    accepted = fingers[:, 0] & (fingers[:, 1:].sum(1) >= 2) & (penetration < MAX_PENETRATION)
    # Object contact: surface points within 5 mm of the right hand's capsule skin.
    aj = torch.from_numpy(all_joints).float()
    rt = torch.from_numpy(rotations).float()
    s, e, r = body.capsules(aj, rt, torch.from_numpy(betas).float())
    right = [i for i, bone in enumerate(body.capsule_bones.tolist()) if bone == 21 or bone >= 37]
    d = capsule_distance(torch.from_numpy(object_points_world).float(), s[:, right], e[:, right], r[:, right])
    object_contact = (d < OBJECT_CONTACT_THRESHOLD).numpy()
    return {
        "marker_contact": marker_contact,
        "object_contact": object_contact,
        "fingers_in_contact": fingers,
        "penetration": penetration,
        "accepted": accepted,
    }


__all__ += ["sample_scene"]
