"""Plausibility checks of generated bodies and motions: do they look like the training data?

The paper's metrics (ADE, skating, PSKL, contact, penetration) do not notice a body that
shrinks, grows or floats: a body that rises 13 cm off the floor even scores *better* on foot
skating. These checks compare each sample with a :class:`BodyReference` (the training data's
proportions and ranges, or the start pose's) and flag what is off. Pure functions over tensors;
:func:`check_motion` bundles them per sample. Definitions and thresholds: docs/metrics.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import Tensor

from graspgen.body.gait import GaitStatistics
from graspgen.body.joints import JOINT_PARENTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set
from graspgen.geometry.surface import marker_to_object_distance

__all__ = [
    "BONES",
    "BodyReference",
    "PlausibilityThresholds",
    "bone_lengths",
    "bone_length_deviation",
    "shoulder_width",
    "foot_height",
    "pelvis_speed",
    "hand_object_distance",
    "hand_depth",
    "heel_skating",
    "body_markers_inside",
    "non_hand_markers",
    "proportion_error",
    "check_motion",
]

#: ``(parent, child)`` of the 21 bones of the 22-joint skeleton.
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(JOINT_PARENTS) if p >= 0)
LEFT_SHOULDER, RIGHT_SHOULDER = 16, 17


def bone_lengths(joints: Tensor) -> Tensor:
    """``(..., 22, 3)`` joints → ``(..., 21)`` bone lengths (metres), in :data:`BONES` order."""
    parents = torch.tensor([p for p, _ in BONES], device=joints.device)
    children = torch.tensor([c for _, c in BONES], device=joints.device)
    return (joints[..., children, :] - joints[..., parents, :]).norm(dim=-1)


def bone_length_deviation(lengths: Tensor, reference: Tensor, short_bone: float = 0.2) -> Tensor:
    """``|length − reference| / max(reference, short_bone)``, elementwise.

    Relative to the bone for limbs; for bones shorter than ``short_bone`` (20 cm: collars, neck,
    feet) relative to 20 cm, so that 1.5 cm on a 10 cm neck — regression noise, not a shrunken
    body — does not count as a 15 % error.
    """
    return (lengths - reference).abs() / reference.clamp_min(short_bone)


def shoulder_width(joints: Tensor) -> Tensor:
    """``(..., 22, 3)`` → ``(...)``: distance between the shoulder joints (16, 17)."""
    return (joints[..., LEFT_SHOULDER, :] - joints[..., RIGHT_SHOULDER, :]).norm(dim=-1)


def foot_height(markers: Tensor, marker_set: str = "f15_p22") -> Tensor:
    """``(..., 143, 3)`` → ``(...)``: height of the lowest foot marker (heels, toes, MT1/5)."""
    return markers[..., load_marker_set(marker_set).feet, 2].amin(dim=-1)


def pelvis_speed(joints: Tensor, fps: float = 30.0) -> Tensor:
    """``(..., T, 22, 3)`` → ``(..., T − 1)``: pelvis speed in m/s between consecutive frames."""
    return (joints[..., 1:, 0, :] - joints[..., :-1, 0, :]).norm(dim=-1) * fps


HANDS = ("right", "left")


def hand_markers(hand: str = "right", marker_set: str = "f15_p22") -> Tensor:
    """``(37,)`` the marker indices of the ``"right"`` or ``"left"`` hand (fingers and palm)."""
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
    ms = load_marker_set(marker_set)
    return ms.right_hand if hand == "right" else ms.left_hand


def hand_object_distance(
    markers: Tensor, points: Tensor, normals: Tensor, marker_set: str = "f15_p22", hand: str = "right"
) -> Tensor:
    """``markers (B, 143, 3)`` and the object ``points, normals (P, 3)`` → ``(B,)``: the
    smallest unsigned distance from a marker of the grasping ``hand`` to the object surface (metres)."""
    hand = markers[:, hand_markers(hand, marker_set)]
    d = marker_to_object_distance(hand, points.expand(len(markers), -1, -1), normals.expand(len(markers), -1, -1))
    return d.abs().amin(dim=-1)


def hand_depth(
    markers: Tensor, points: Tensor, normals: Tensor, marker_set: str = "f15_p22", hand: str = "right"
) -> Tensor:
    """``markers (B, 143, 3)`` and the object ``points, normals (P, 3)`` → ``(B,)``: how deep the
    deepest marker of the grasping ``hand`` is inside the object (metres, 0 when none is inside)."""
    hand = markers[:, hand_markers(hand, marker_set)]
    d = marker_to_object_distance(hand, points.expand(len(markers), -1, -1), normals.expand(len(markers), -1, -1))
    return (-d).clamp_min(0).amax(dim=-1)


def heel_skating(markers: Tensor, fps: float = 30.0, marker_set: str = "f15_p22") -> Tensor:
    """``(K, T, 143, 3)`` → ``(K,)``: foot skating of each motion's heel markers (the fraction of
    (step, heel) pairs within 5 cm of the floor moving faster than 75 mm/s,
    :func:`graspgen.metrics.functional.foot_skating`)."""
    from graspgen.metrics.functional import foot_skating_counts

    heels = markers[:, :, load_marker_set(marker_set).heels]
    counts = [foot_skating_counts(h[None], fps) for h in heels]
    return torch.stack([n.double() / total for n, total in counts])


def non_hand_markers(marker_set: str = "f15_p22") -> Tensor:
    """``(N,)`` bool: the markers that are not on a hand (fingers, palm and hand groups)."""
    ms = load_marker_set(marker_set)
    keep = torch.ones(len(ms), dtype=torch.bool)
    keep[torch.cat([ms.groups["fingers"], ms.groups["palm"], ms.groups["hand"]])] = False
    return keep


def proportion_error(joints: Tensor, reference: BodyReference) -> tuple[Tensor, Tensor]:
    """``(..., 22, 3)`` → ``(largest bone_length_deviation (...), relative shoulder-width
    deviation (...))`` against ``reference``."""
    ref_bones = torch.tensor(reference.bone_lengths, dtype=joints.dtype, device=joints.device)
    bones = bone_length_deviation(bone_lengths(joints), ref_bones).amax(dim=-1)
    return bones, (shoulder_width(joints) / reference.shoulder_width - 1).abs()


def body_markers_inside(
    markers: Tensor, points: Tensor, normals: Tensor, margin: float = 0.005, marker_set: str = "f15_p22"
) -> Tensor:
    """``(B, 143, 3)`` → ``(B,)`` int: markers other than the hands' (:func:`non_hand_markers`)
    that lie more than ``margin`` inside the object."""
    body = markers[:, non_hand_markers(marker_set).to(markers.device)]
    d = marker_to_object_distance(body, points.expand(len(markers), -1, -1), normals.expand(len(markers), -1, -1))
    return (d < -margin).sum(dim=-1)


SUPPORT_MARGIN = 0.001
"""Metres a marker must be inside the support (table, shelf) to count as in it: a hand resting
on the top reads a fraction of a millimetre either side."""


def markers_in_support(markers: Tensor, support_distance, margin: float = SUPPORT_MARGIN) -> Tensor:
    """``(..., N, 3)`` markers and the support's signed distance (a callable ``(..., 3) → (...)``,
    negative inside, e.g. :meth:`graspgen.geometry.support.Support.signed_distance`) → ``(...)``
    int: how many markers are more than ``margin`` inside it."""
    return (support_distance(markers) < -margin).sum(dim=-1)


WALKING_CLIP_PATH = 0.5
"""Metres a training clip's pelvis must travel for its speed to count towards ``walk_speed``."""

WALK_SPEED = 0.795
"""``BodyReference.walk_speed`` of the built-in synthetic ``medium`` build (seed 0), m/s."""


@dataclass
class BodyReference:
    """What a plausible body looks like: proportions and ranges of the training data.

    Attributes:
        bone_lengths: ``(21,)`` mean bone lengths (metres, :data:`BONES` order).
        shoulder_width: mean shoulder width (metres).
        foot_height: height of the lowest foot marker of a body standing on the floor.
        max_pelvis_speed: the fastest pelvis speed of the training clips (m/s).
        max_start_distance: the farthest horizontal start-pelvis → object distance of the
            training clips (metres).
        object_height_range: ``(low, high)`` object centroid heights of the training grasps.
        walk_speed: how fast the training clips walk (m/s): the median, over the clips whose
            pelvis travels more than 0.5 m, of the 90th-percentile pelvis speed (default: the
            built-in synthetic ``medium`` build, seed 0, that the shipped model is trained on);
            walks from far starts go at it (:mod:`graspgen.pipeline.walk`).
        gait: how the training clips step (:class:`graspgen.body.gait.GaitStatistics`; the
            motion refinement plans its footsteps with it).
        source: where the numbers come from.
    """

    bone_lengths: list[float]
    shoulder_width: float
    foot_height: float = 0.03
    max_pelvis_speed: float = 2.0
    max_start_distance: float = 2.5
    object_height_range: tuple[float, float] = (0.3, 1.6)
    walk_speed: float = WALK_SPEED
    gait: GaitStatistics = field(default_factory=GaitStatistics)
    source: str = "defaults"

    @classmethod
    def from_pose(cls, joints: Tensor, markers: Tensor | None = None, source: str = "start pose") -> BodyReference:
        """Proportions of one body ``joints (22, 3)`` (and its foot height from ``markers``);
        the ranges keep their defaults."""
        joints = joints.detach().double().cpu()
        kw = {}
        if markers is not None:
            kw["foot_height"] = float(foot_height(markers.detach().double().cpu()))
        return cls(bone_lengths(joints).tolist(), float(shoulder_width(joints)), source=source, **kw)

    @classmethod
    def from_motion_cache(
        cls, cache_dir, grasp_motion_dir=None, grasp_pose_dir=None, max_frames: int = 20000
    ) -> BodyReference:
        """Statistics of a motion cache (train split), with the clip ranges of a grasp_motion
        cache and the object heights of a grasp_pose cache when given."""
        import numpy as np

        from graspgen.data.cache import GraspPoseCache, MotionCache

        cache = MotionCache.open(cache_dir, kinds=("motion", "grasp_motion"))
        starts, lengths = cache.starts_lengths(("train",))
        rows = (
            np.concatenate([np.arange(s, s + n) for s, n in zip(starts, lengths)])
            if len(starts)
            else np.arange(cache.num_frames)
        )
        rows = rows[:: max(1, len(rows) // max_frames)]
        joints = torch.from_numpy(np.array(cache.joints[rows])).double()
        markers = torch.from_numpy(np.array(cache.markers[rows])).double()
        ref = cls(
            bone_lengths(joints).mean(0).tolist(),
            float(shoulder_width(joints).mean()),
            foot_height=float(foot_height(markers).median()),
            source=f"train split of {cache_dir}",
        )
        if grasp_motion_dir is not None:
            clips = MotionCache.open(grasp_motion_dir, kinds=("grasp_motion",))
            speeds, distances, paths, contacts, ankles, walking = [], [], [], [], [], []
            for q in clips.sequences:
                if q["split"] != "train":
                    continue
                rows = slice(q["start"], q["start"] + q["length"])
                j = torch.from_numpy(np.array(clips.joints[rows])).double()
                speed = pelvis_speed(j, clips.fps)
                speeds.append(float(speed.max()))
                if float(speed.sum()) / clips.fps > WALKING_CLIP_PATH:
                    walking.append(float(torch.quantile(speed, 0.9)))
                end = q["start"] + int(q.get("grasp_frame", q["length"] - 1))
                obj = np.asarray(clips.object_transl[end])[:2]
                distances.append(float(np.linalg.norm(obj - np.asarray(j[0, 0, :2]))))
                paths.append(j[:, 0, :2].numpy())
                contacts.append(np.array(clips.foot_contact[rows]))
                ankles.append(j[:, [7, 8], 2].numpy())
            if speeds:
                ref.max_pelvis_speed, ref.max_start_distance = max(speeds), max(distances)
            if walking:
                ref.walk_speed = float(np.median(walking))
            if len(paths) >= 2:
                ref.gait = GaitStatistics.from_clips(
                    paths, contacts, ankles, source=f"train clips of {grasp_motion_dir}"
                )
        if grasp_pose_dir is not None:
            poses = GraspPoseCache.open(grasp_pose_dir)
            z = np.asarray(poses.object_transl)[:, 2]
            if len(z):
                ref.object_height_range = (float(z.min()), float(z.max()))
        return ref

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> BodyReference:
        d = dict(d)
        if "object_height_range" in d:
            d["object_height_range"] = tuple(d["object_height_range"])
        if isinstance(d.get("gait"), dict):
            d["gait"] = GaitStatistics(**d["gait"])
        return cls(**d)


@dataclass
class PlausibilityThresholds:
    """When a sample fails a check (metres, m/s, fractions).

    Attributes:
        bone_tolerance: largest bone-length deviation (:func:`bone_length_deviation`) and
            relative shoulder-width deviation (10 %).
        floating, sinking: lowest foot marker above / below the reference foot height by more.
        speed_factor: peak pelvis speed above ``speed_factor × reference.max_pelvis_speed``.
        hand_distance: final closest right-hand marker farther from the object than this.
        hand_depth: the deepest right-hand marker at the grasp further inside the object.
        skating: heel skating of the motion (:func:`heel_skating`) above this.
        body_inside: more non-hand markers inside the object than this.
        support_inside: more markers inside the support (the table) than this, in any frame.
    """

    bone_tolerance: float = 0.10
    floating: float = 0.05
    sinking: float = 0.03
    speed_factor: float = 1.5
    hand_distance: float = 0.02
    hand_depth: float = 0.005
    skating: float = 0.2
    body_inside: int = 0
    support_inside: int = 0


def check_motion(
    joints: Tensor,
    markers: Tensor,
    object_points: Tensor,
    object_normals: Tensor,
    reference: BodyReference,
    thresholds: PlausibilityThresholds | None = None,
    fps: float = 30.0,
    hand: str = "right",
    support_distance=None,
) -> list[dict]:
    """Per-sample plausibility of ``K`` motions.

    Args:
        joints: ``(K, T, 22, 3)`` world; markers: ``(K, T, 143, 3)`` world (frame T−1 is the grasp).
        object_points, object_normals: ``(P, 3)`` world.
        reference: the body and ranges to compare with.
        hand: the grasping hand (``"right"`` or ``"left"``; a motion's ``metadata["hand"]``).
        support_distance: the signed distance of the support the object stands on (a callable
            ``(..., 3) → (...)``), or ``None``.

    Returns:
        ``K`` dicts: ``bone_length_error`` (largest :func:`bone_length_deviation` of any bone
        in any frame),
        ``shoulder_width_error`` (at the grasp), ``foot_height_start``, ``foot_height_end`` (m),
        ``peak_pelvis_speed`` (m/s), ``final_hand_distance`` (m), ``hand_depth`` (m, the
        deepest right-hand marker inside the object at the grasp), ``heel_skating`` (fraction),
        ``body_markers_inside`` (grasp frame), with a support ``support_markers_inside`` (the
        most markers inside it in any frame, :func:`markers_in_support`), and ``failed``: the
        names of the checks the sample fails.
    """
    t = thresholds or PlausibilityThresholds()
    if joints.dim() != 4 or joints.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f"joints must be (K, T, {NUM_JOINTS}, 3), got {tuple(joints.shape)}")
    bones = proportion_error(joints, reference)[0].amax(dim=-1)  # (K,) worst frame
    shoulders = proportion_error(joints[:, -1], reference)[1]  # at the grasp
    feet_start, feet_end = foot_height(markers[:, 0]), foot_height(markers[:, -1])
    speed = pelvis_speed(joints, fps).amax(dim=-1) if joints.shape[1] > 1 else torch.zeros(len(joints))
    points, normals = object_points.to(markers), object_normals.to(markers)
    grasping = hand
    hand = hand_object_distance(markers[:, -1], points, normals, hand=grasping)
    depth = hand_depth(markers[:, -1], points, normals, hand=grasping)
    skating = heel_skating(markers, fps) if markers.shape[1] > 1 else torch.zeros(len(markers))
    inside = body_markers_inside(markers[:, -1], points, normals)
    in_support = None
    if support_distance is not None:
        in_support = markers_in_support(markers, support_distance).amax(dim=-1)  # (K,) worst frame
    reports = []
    for k in range(len(joints)):
        failed = []
        if bones[k] > t.bone_tolerance:
            failed.append("bone_lengths")
        if shoulders[k] > t.bone_tolerance:
            failed.append("shoulder_width")
        for name, h in (("start", feet_start[k]), ("end", feet_end[k])):
            if h > reference.foot_height + t.floating:
                failed.append(f"floating_{name}")
            elif h < reference.foot_height - t.sinking:
                failed.append(f"sinking_{name}")
        if speed[k] > t.speed_factor * reference.max_pelvis_speed:
            failed.append("pelvis_speed")
        if hand[k] > t.hand_distance:
            failed.append("hand_object_distance")
        if depth[k] > t.hand_depth:
            failed.append("hand_inside_object")
        if skating[k] > t.skating:
            failed.append("foot_skating")
        if inside[k] > t.body_inside:
            failed.append("body_inside_object")
        if in_support is not None and in_support[k] > t.support_inside:
            failed.append("body_inside_support")
        reports.append(
            {
                "bone_length_error": float(bones[k]),
                "shoulder_width_error": float(shoulders[k]),
                "foot_height_start": float(feet_start[k]),
                "foot_height_end": float(feet_end[k]),
                "peak_pelvis_speed": float(speed[k]),
                "final_hand_distance": float(hand[k]),
                "hand_depth": float(depth[k]),
                "heel_skating": float(skating[k]),
                "body_markers_inside": int(inside[k]),
                **({} if in_support is None else {"support_markers_inside": int(in_support[k])}),
                "failed": failed,
            }
        )
    return reports
