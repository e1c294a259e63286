"""Motions of any length: a walk to the object, then the infilling network's final approach.

The infilling network makes motions of its own length (61 frames, 2 s; its frame embedding
does not extend) from starts about as far as its training clips (``BodyReference.
max_start_distance``). A start that is farther, or from which the straight way to the grasp
runs through the table or the object, gets a **walk** (:func:`walk_into_approach`):

1. the network makes the final approach from an *approach start* — the start body standing
   ``approach_distance`` metres in front of the grasp, facing the way the grasp faces
   (:func:`approach_start`);
2. the walk goes from the start pose along the shortest path around the obstacles (the table
   and the object, grown by the body's radius; :func:`graspgen.geometry.paths.shortest_path`)
   to where the approach is at its fastest, at the training data's walking speed, speeding up
   from rest and arriving at the approach's own speed and heading;
3. the approach's frames from there on follow, so that the motion is one walk, without a stop.

The legs are not made here: the procedural body plans the footsteps along the whole pelvis path
(:func:`graspgen.refine.compose_motion`), so the walk steps all the way.

Arrays are ``float64`` numpy per motion; the joints go back as torch tensors.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import Tensor

from graspgen.body.gait import smoothstep
from graspgen.body.joints import NUM_JOINTS, body_forward
from graspgen.geometry.paths import (
    convex_hull,
    inflate_polygon,
    inside_polygon,
    path_length,
    point_at,
    round_corners,
    segment_enters_polygon,
    tangent_at,
)
from graspgen.geometry.rotations import rotation_about_z

__all__ = [
    "WalkSettings",
    "approach_start",
    "heading_of",
    "needs_walk",
    "obstacle_footprints",
    "plan_lengths",
    "resample_frames",
    "walk_into_approach",
]


@dataclass
class WalkSettings:
    """How a walk is made (:mod:`graspgen.pipeline.walk`).

    Attributes:
        approach_distance: metres in front of the grasp pelvis where the network's final
            approach starts (the training clips start 0.5–1.5 m away).
        body_radius: metres the obstacles' footprints grow by for the walk's path.
        clearance: metres the footprints grow by when deciding whether the straight way from
            the start to the grasp is free (the body then comes no closer than this).
        speed_up: seconds of speeding up from rest.
        slow_down: seconds of the change from walking speed to the approach's speed.
        turn: seconds the start body takes to turn from its heading to the path's.
        blend: frames over which the walking pose turns into the approach's first pose.
        corner_radius: metres of the path rounded at each corner.
    """

    approach_distance: float = 1.0
    body_radius: float = 0.35
    clearance: float = 0.1
    speed_up: float = 0.8
    slow_down: float = 0.4
    turn: float = 0.7
    blend: int = 15
    corner_radius: float = 0.35

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not value >= 0:
                raise ValueError(f"WalkSettings.{name} must be >= 0, got {value!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def heading_of(joints: Tensor) -> Tensor:
    """``(..., 22, 3)`` joints → ``(...)`` headings (radians, 0 = facing +y, counter-clockwise)."""
    f = body_forward(joints)
    return torch.atan2(-f[..., 0], f[..., 1])


def _wrap(x):
    return (np.asarray(x) + np.pi) % (2 * np.pi) - np.pi


def _smoothstep_integral(u):
    """``∫₀ᵘ smoothstep``, ``u`` in ``[0, 1]``."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 - 0.5 * u**4


def approach_start(start_joints: Tensor, grasp_joints: Tensor, distance: float) -> Tensor:
    """The start body standing ``distance`` metres in front of each grasp, facing the way the
    grasp faces: ``(K, 22, 3)`` from starts and grasps ``(K, 22, 3)`` (world). Its pelvis keeps
    the start's height; its pose is the start's, turned."""
    turn = rotation_about_z(heading_of(grasp_joints) - heading_of(start_joints))  # (K, 3, 3)
    fwd = body_forward(grasp_joints)[..., :2]
    fwd = fwd / fwd.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    placed = torch.einsum("kij,knj->kni", turn, start_joints - start_joints[:, :1])
    pelvis = torch.cat([grasp_joints[:, 0, :2] - distance * fwd, start_joints[:, 0, 2:]], dim=-1)
    return placed + pelvis[:, None]


def obstacle_footprints(object_points: Tensor, support=None) -> list[np.ndarray]:
    """The floor outlines a walk goes around: the object's (convex hull of its points) and the
    support's (:meth:`graspgen.geometry.support.Support.footprint`), each ``(N, 2)``."""
    out = [convex_hull(object_points[:, :2].detach().cpu().double().numpy())]
    if support is not None:
        out.append(np.asarray(support.footprint(), dtype=np.float64))
    return [o for o in out if len(o) >= 3]


def needs_walk(
    start_xy: np.ndarray,
    grasp_xy: np.ndarray,
    footprints: list[np.ndarray],
    max_distance: float,
    clearance: float,
    grown: list[np.ndarray] | None = None,
) -> str | None:
    """Why a start needs a walk before the final approach, or ``None``: ``"far"`` when it is
    farther from the grasp than ``max_distance`` (what the training clips cover), ``"blocked"``
    when the straight way to the grasp enters a footprint grown by ``clearance`` (``grown``: those
    grown footprints, when the caller has them already; a grown one that holds the grasp pelvis is
    checked ungrown: the grasp stands at it)."""
    start_xy, grasp_xy = np.asarray(start_xy, np.float64), np.asarray(grasp_xy, np.float64)
    if grown is None:
        grown = [inflate_polygon(poly, clearance) for poly in footprints]
    for poly, wide in zip(footprints, grown, strict=True):
        if inside_polygon(grasp_xy, wide):
            wide = poly  # the grasp stands close to it: only the footprint itself
            if inside_polygon(grasp_xy, wide):
                continue
        if segment_enters_polygon(start_xy, grasp_xy, wide):
            return "blocked"
    if float(np.linalg.norm(grasp_xy - start_xy)) > max_distance:
        return "far"
    return None


def _splice_frame(approach: np.ndarray, fps: float) -> tuple[int, np.ndarray]:
    """The approach frame where its pelvis is fastest in its first 60 % (at least frame 3), and
    the horizontal pelvis velocity there ``(2,)`` m/s."""
    p = approach[:, 0, :2]
    v = np.gradient(p, axis=0) * fps
    speed = np.linalg.norm(v, axis=-1)
    last = max(4, int(0.6 * (len(p) - 1)))
    j = 3 + int(np.argmax(speed[3:last]))
    return j, v[j]


def _walk_duration(length: float, v_end: float, speed: float, s: WalkSettings) -> float:
    """Seconds to walk ``length`` metres at ``speed`` with the settings' speed-up and slow-down."""
    return max((length - 0.5 * v_end * s.slow_down) / max(speed, 1e-6) + 0.5 * (s.speed_up + s.slow_down), 0.2)


def _arc_lengths(times: np.ndarray, length: float, v_end: float, s: WalkSettings) -> tuple[np.ndarray, float]:
    """Arc lengths ``(T,)`` along a path of ``length`` metres at ``times`` (0 … τ): speeding up
    from rest over ``speed_up`` s, a cruise, then easing to ``v_end`` over ``slow_down`` s, so
    that the last time is at the path's end; and the cruise speed."""
    tau = float(times[-1])
    a = min(s.speed_up, 0.45 * tau)
    b = min(s.slow_down, 0.3 * tau)
    cruise = (length - 0.5 * v_end * b) / max(tau - 0.5 * a - 0.5 * b, 1e-6)
    arc = np.empty_like(times)
    up = times < a
    arc[up] = cruise * a * _smoothstep_integral(times[up] / max(a, 1e-9))
    s_up = cruise * a * 0.5
    mid = (times >= a) & (times < tau - b)
    arc[mid] = s_up + cruise * (times[mid] - a)
    s_mid = s_up + cruise * max(tau - a - b, 0.0)
    down = times >= tau - b
    u = (times[down] - (tau - b)) / max(b, 1e-9)
    arc[down] = s_mid + cruise * b * u + (v_end - cruise) * b * _smoothstep_integral(u)
    return arc, cruise


def _walk(
    start: np.ndarray,
    path: np.ndarray,
    approach: np.ndarray,
    j: int,
    v_end: np.ndarray,
    frames: int,
    fps: float,
    s: WalkSettings,
) -> tuple[np.ndarray, float]:
    """The walk's joints ``(frames, 22, 3)``: from ``start (22, 3)`` along ``path (N, 2)`` (which
    ends at the approach's pelvis at frame ``j``) into the pose of ``approach[j]``; its last frame
    is ``approach[j]``. Returns the joints and the cruise speed."""
    times = np.arange(frames, dtype=np.float64) / fps
    length = path_length(path)
    arc, cruise = _arc_lengths(times, length, float(np.linalg.norm(v_end)), s)
    xy = point_at(path, arc)
    tangent = tangent_at(path, arc)
    path_yaw = np.arctan2(-tangent[:, 0], tangent[:, 1])
    start_t, end_t = torch.from_numpy(start), torch.from_numpy(approach[j])
    start_yaw, end_yaw = float(heading_of(start_t)), float(heading_of(end_t))
    turn = smoothstep(times / max(s.turn, 1e-9))
    yaw = start_yaw + turn * _wrap(path_yaw - start_yaw)
    blend = smoothstep((np.arange(frames) - (frames - 1 - s.blend)) / max(s.blend, 1))
    yaw = np.unwrap(yaw)
    yaw = yaw + blend * _wrap(end_yaw - yaw)
    # each pose relative to its pelvis, un-turned (row vectors: x Rz(ψ) = Rz(−ψ) x)
    rel_start = ((start_t - start_t[:1]) @ rotation_about_z(torch.tensor(start_yaw, dtype=torch.float64))).numpy()
    rel_end = ((end_t - end_t[:1]) @ rotation_about_z(torch.tensor(end_yaw, dtype=torch.float64))).numpy()
    rel = rel_start[None] + blend[:, None, None] * (rel_end - rel_start)[None]
    z = start[0, 2] + blend * (approach[j, 0, 2] - start[0, 2])
    joints = np.einsum("tij,tnj->tni", rotation_about_z(torch.from_numpy(yaw)).numpy(), rel)
    joints[..., :2] += xy[:, None]
    joints[..., 2] += z[:, None]
    joints[0], joints[-1] = start, approach[j]
    return joints, cruise


def plan_lengths(
    paths: list[np.ndarray],
    approaches: np.ndarray,
    fps: float,
    speed: float,
    settings: WalkSettings,
    num_frames: int | None = None,
) -> tuple[int, list[int], list[np.ndarray]]:
    """The common length ``T`` of K walks-into-approaches, each walk's frame count and splice.

    Args:
        paths: per motion the walk's path ``(N, 2)`` from the start pelvis to the approach start.
        approaches: ``(K, A, 22, 3)`` the network's approaches.
        speed: walking speed (m/s); num_frames: ``T`` when the user sets it.

    Returns:
        ``(T, splice frames j_k, end velocities (2,))``; the walk of motion k has
        ``T − (A − 1 − j_k)`` frames.
    """
    a = approaches.shape[1]
    splices, velocities, lengths = [], [], []
    for path, approach in zip(paths, approaches, strict=True):
        j, v = _splice_frame(approach, fps)
        splices.append(j)
        velocities.append(v)
        lengths.append(path_length(path) + float(np.linalg.norm(approach[j, 0, :2] - path[-1])))
    if num_frames is None:
        per = [
            int(round(_walk_duration(n, float(np.linalg.norm(v)), speed, settings) * fps)) + 1 + (a - 1 - j)
            for n, v, j in zip(lengths, velocities, splices, strict=True)
        ]
        num_frames = max(per)
    return int(num_frames), splices, velocities


def walk_into_approach(
    start_joints: Tensor,
    approaches: Tensor,
    paths: list[np.ndarray],
    fps: float,
    speed: float,
    settings: WalkSettings | None = None,
    num_frames: int | None = None,
    max_speed: float | None = None,
) -> tuple[Tensor, dict]:
    """K walks, each from a start pose along its path into the network's final approach.

    Args:
        start_joints: ``(K, 22, 3)`` world start poses.
        approaches: ``(K, A, 22, 3)`` the network's motions from the approach starts
            (:func:`approach_start`) to the grasps.
        paths: per motion ``(N, 2)`` the walk's path from the start pelvis to the approach start
            (:func:`graspgen.geometry.paths.shortest_path`).
        speed: the walking speed (m/s; ``BodyReference.walk_speed``).
        num_frames: the motions' length ``T`` (``None``: from the walking speed).
        max_speed: refuse a ``num_frames`` that would make a walk faster than this (m/s).

    Returns:
        ``(joints (K, T, 22, 3), info)``: frame 0 is the start pose and frame T−1 the grasp;
        ``info`` has per motion the ``walk_frames``, ``splice_frame`` (of the approach),
        ``path_length`` (m), ``cruise_speed`` (m/s) and the ``path`` (its corners).

    Raises:
        ValueError: ``num_frames`` leaves too little time to walk (the message gives the
            speed it would take).
    """
    s = settings or WalkSettings()
    if start_joints.dim() != 3 or start_joints.shape[1:] != (NUM_JOINTS, 3):
        raise ValueError(f"start_joints must be (K, {NUM_JOINTS}, 3), got {tuple(start_joints.shape)}")
    k, a = approaches.shape[:2]
    if len(start_joints) != k or len(paths) != k:
        raise ValueError(f"{len(start_joints)} starts, {k} approaches and {len(paths)} paths: give one each")
    starts = start_joints.detach().cpu().double().numpy()
    app = approaches.detach().cpu().double().numpy()
    t, splices, velocities = plan_lengths(paths, app, fps, speed, s, num_frames)
    out, info = [], {"walk_frames": [], "splice_frame": [], "path_length": [], "cruise_speed": [], "path": []}
    for i in range(k):
        j = splices[i]
        frames = t - (a - 1 - j)
        if frames < 3:
            raise ValueError(f"num_frames = {t} is too short for a walk: the final approach alone takes {a - j} frames")
        path = np.vstack([paths[i], app[i, j, 0, :2][None]])
        path = round_corners(path, s.corner_radius)
        walk, cruise = _walk(starts[i], path, app[i], j, velocities[i], frames, fps, s)
        if max_speed is not None and cruise > max_speed:
            seconds = (t - 1) / fps
            raise ValueError(
                f"a motion of {t} frames ({seconds:.2f} s) would have to walk {path_length(path):.2f} m at "
                f"{cruise:.2f} m/s, faster than the training clips' fastest pelvis ({max_speed:.2f} m/s): "
                "give more frames (num_frames / duration) or leave them to the distance (None)"
            )
        out.append(np.concatenate([walk, app[i, j + 1 :]], axis=0))
        info["walk_frames"].append(int(frames))
        info["splice_frame"].append(int(j))
        info["path_length"].append(round(path_length(path), 4))
        info["cruise_speed"].append(round(float(cruise), 4))
        info["path"].append(np.round(paths[i], 4).tolist())
    joints = torch.from_numpy(np.stack(out)).to(start_joints)
    return joints, info


def resample_frames(motion: Tensor, num_frames: int) -> Tensor:
    """``(K, A, N, 3)`` → ``(K, num_frames, N, 3)`` by linear interpolation in time; the first
    and last frames are kept exactly."""
    a = motion.shape[1]
    if num_frames == a:
        return motion
    if num_frames < 2:
        raise ValueError(f"num_frames must be >= 2, got {num_frames}")
    x = torch.linspace(0, a - 1, num_frames, dtype=torch.float64)
    lo = x.floor().long().clamp(max=a - 2)
    w = (x - lo).to(motion)[None, :, None, None]
    out = motion[:, lo] * (1 - w) + motion[:, lo + 1] * w
    out[:, 0], out[:, -1] = motion[:, 0], motion[:, -1]
    return out
