"""What the interactive viewer (:mod:`graspgen.viz.viewer`) shows, as plain arrays: per motion and
sample the body surface, the 143 markers coloured by contact and the 22 joints at every frame, the
object, the support, the floor and a camera. Nothing here imports viser, so the content is built
and checked without a server.

World frame: metres, z-up, floor z = 0. Several motions are shown side by side: each one's
group is moved horizontally so that its object stands ``offset`` metres to the screen-right of
the previous one's (:func:`build_scene`).

The procedural body's capsule skin is rigid per bone, so it is sent once and posed per frame by
its 52 bones (:class:`RigidSkin`); a fitted SMPL-X surface, or the capsule body built from the
joints of a motion without a body, is sent as vertices per frame.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from graspgen.body.joints import JOINT_PARENTS
from graspgen.geometry.rotations import matrix_to_quaternion
from graspgen.viz.shapes import BODY_COLOUR, body_forward, body_parts, contact_colour, merge

__all__ = [
    "CAMERA_FOV",
    "RECORDED_COLOUR",
    "RigidSkin",
    "SampleTrack",
    "MotionLayer",
    "ViewerScene",
    "build_scene",
    "clip_motion",
    "matrix_to_wxyz",
    "skeleton_segments",
]

# A 3/4 view from the grasping hand's side, a little in front of the person, from above.
_CAMERA_AZIMUTH = math.radians(15.0)
_CAMERA_ELEVATION = math.radians(22.0)
CAMERA_FOV = math.radians(45.0)
# A recorded clip's body: green-grey, apart from the generated (blue) body, the object and the table.
RECORDED_COLOUR = np.array([0.45, 0.68, 0.50])


def matrix_to_wxyz(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z; w ≥ 0, viser's order) of rotation matrices
    ``(..., 3, 3)`` (:func:`graspgen.geometry.rotations.matrix_to_quaternion`)."""
    return matrix_to_quaternion(torch.as_tensor(np.asarray(matrix, np.float64))).numpy()


def skeleton_segments(joints: np.ndarray) -> np.ndarray:
    """``(21, 2, 3)`` bone segments (parent joint, child joint) of ``joints (22, 3)``."""
    j = np.asarray(joints)
    children = np.arange(1, len(JOINT_PARENTS))
    return np.stack([j[np.asarray(JOINT_PARENTS)[children]], j[children]], 1)


@dataclass
class RigidSkin:
    """A surface of rigid pieces (the procedural body's capsules): vertex v moves with bone
    ``vertex_bones[v]``.

    Attributes:
        vertices: ``(V, 3)`` the surface at frame 0 (the bind pose).
        faces: ``(F, 3)``.
        vertex_bones: ``(V,)`` bone of each vertex.
        rotations: ``(T, B, 3, 3)`` world rotation of every bone at every frame.
        positions: ``(T, B, 3)`` world origin (joint) of every bone at every frame.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_bones: np.ndarray
    rotations: np.ndarray
    positions: np.ndarray

    @property
    def num_bones(self) -> int:
        return self.rotations.shape[1]

    def pose(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """``wxyz (B, 4)`` and ``positions (B, 3)`` of the bones at frame ``t``."""
        return matrix_to_wxyz(self.rotations[t]), self.positions[t]

    def vertices_at(self, t: int) -> np.ndarray:
        """``(V, 3)`` the surface at frame ``t``: R_t R_0ᵀ (v − p_0) + p_t per vertex's bone (what
        a skinned mesh bound at frame 0 draws)."""
        b = self.vertex_bones
        local = np.einsum("vji,vj->vi", self.rotations[0][b], self.vertices - self.positions[0][b])
        return np.einsum("vij,vj->vi", self.rotations[t][b], local) + self.positions[t][b]


@dataclass
class SampleTrack:
    """One sample of one motion: what it shows at each of its T frames.

    Attributes:
        name: scene path of its group, e.g. ``"/sample_0"`` (``"/clip_3/sample_0"`` side by side).
        sample: its index in the motion file.
        markers: ``(T, 143, 3)``; marker_colours: ``(143, 3)`` in [0, 1], grey → red by the
            predicted (or recorded) contact.
        joints: ``(T, 22, 3)``.
        skin: the procedural body's capsule skin posed by bones, or ``None``.
        surface: ``(T, V, 3)`` a surface sent per frame (fitted SMPL-X, or capsules on the
            joints of a motion without a body) when there is no ``skin``; surface_faces ``(F, 3)``.
    """

    name: str
    sample: int
    markers: np.ndarray
    marker_colours: np.ndarray
    joints: np.ndarray
    skin: RigidSkin | None = None
    surface: np.ndarray | None = None
    surface_faces: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return self.markers.shape[0]

    @property
    def faces(self) -> np.ndarray:
        return self.skin.faces if self.skin is not None else self.surface_faces

    def surface_at(self, t: int) -> np.ndarray:
        """``(V, 3)`` the body surface at frame ``t``."""
        return self.skin.vertices_at(t) if self.skin is not None else self.surface[t]


@dataclass
class MotionLayer:
    """One motion file (or dataset clip) in the scene, in its own world coordinates; its group
    is placed at ``position``.

    Attributes:
        name: scene path of its group (``""`` when it is the only motion).
        label: text shown above it when there are several.
        position: ``(3,)`` translation of its group; yaw: its turn about +z (radians), applied
            first (``world = Rz(yaw) @ p + position``).
        fps: its frame rate; num_frames: T.
        tracks: the samples shown.
        object_vertices, object_faces: ``(V, 3)``, ``(F, 3)`` the object mesh, or ``None``.
        object_points: ``(P, 3)`` drawn when there is no mesh.
        support_vertices, support_faces: the table/shelf mesh, or ``None``.
        recorded: a dataset clip (:func:`clip_motion`), drawn in :data:`RECORDED_COLOUR` so that it
            is told from the generated motions (:data:`~graspgen.viz.shapes.BODY_COLOUR`).
    """

    name: str
    label: str
    position: np.ndarray
    fps: float
    num_frames: int
    tracks: list[SampleTrack]
    yaw: float = 0.0
    object_vertices: np.ndarray | None = None
    object_faces: np.ndarray | None = None
    object_points: np.ndarray | None = None
    support_vertices: np.ndarray | None = None
    support_faces: np.ndarray | None = None
    recorded: bool = False

    @property
    def body_colour(self) -> np.ndarray:
        """``(3,)`` RGB in [0, 1] of its bodies."""
        return RECORDED_COLOUR if self.recorded else BODY_COLOUR


@dataclass
class ViewerScene:
    """Everything the viewer draws: the motions, the scene clock, the floor and the camera.

    Attributes:
        layers: the motions, each with its samples.
        fps: the scene clock's frame rate (the first motion's); num_frames: frames of the longest
            motion at that rate (a shorter one holds its last frame).
        camera_position, camera_look_at: ``(3,)`` the initial camera, world; camera_fov: radians.
        floor_centre: ``(3,)``; floor_size: metres (a square grid at z = 0).
    """

    layers: list[MotionLayer]
    fps: float
    num_frames: int
    camera_position: np.ndarray
    camera_look_at: np.ndarray
    camera_fov: float = CAMERA_FOV
    floor_centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    floor_size: float = 6.0

    def layer_frame(self, layer: MotionLayer, t: int) -> int:
        """The frame of ``layer`` shown at scene frame ``t`` (its last one after it ends)."""
        return int(min(round(t * layer.fps / self.fps), layer.num_frames - 1))

    @property
    def tracks(self) -> list[SampleTrack]:
        return [t for layer in self.layers for t in layer.tracks]

    @staticmethod
    def to_world(layer: MotionLayer, points: np.ndarray) -> np.ndarray:
        """``(..., 3)`` points of ``layer``'s own coordinates in the scene's world."""
        return np.asarray(points) @ _rotation_z(layer.yaw).T + layer.position


# ---- building ----------------------------------------------------------------------------------


def _np(x) -> np.ndarray | None:
    if x is None:
        return None
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def _procedural_skin(motion, k: int) -> RigidSkin:
    """The capsule skin of sample ``k`` of a procedural-body motion, posed by its bones."""
    import torch

    from graspgen.body.procedural import ProceduralBody

    body = ProceduralBody()
    p = {name: v.detach().cpu().float() for name, v in motion.body_params.items()}
    t = p["angles"].shape[1]
    with torch.no_grad():
        out = body.forward_angles(p["angles"][k], p["transl"][k], p["betas"][k].expand(t, -1), return_vertices=True)
    caps = body.capsule_bones.numpy()
    per_capsule = out.vertices.shape[1] // len(caps)
    return RigidSkin(
        vertices=out.vertices[0].numpy().astype(np.float64),
        faces=body.faces.numpy(),
        vertex_bones=np.repeat(caps, per_capsule),
        rotations=out.rotations.numpy().astype(np.float64),
        positions=out.all_joints.numpy().astype(np.float64),
    )


def _joint_capsules(joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T, V, 3)`` and ``(F, 3)``: the renderer's capsule body on the joints of every frame
    (without the marker hands, whose outline changes its vertex count from frame to frame)."""
    frames, faces = [], None
    for j in joints:
        parts = merge(body_parts(j))
        verts = np.concatenate([p.vertices for p in parts])
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts[:-1]])
        f = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)])
        if faces is None:
            faces = f
        elif f.shape != faces.shape:  # every frame must share one topology
            raise ValueError(f"capsule body topology changed between frames ({faces.shape} → {f.shape})")
        frames.append(verts)
    return np.stack(frames).astype(np.float32), faces


def _track(motion, k: int, name: str) -> SampleTrack:
    markers = _np(motion.markers[k]).astype(np.float64)
    joints = _np(motion.joints[k]).astype(np.float64)
    colours = contact_colour(_np(motion.marker_contact[k]))
    track = SampleTrack(name=name, sample=k, markers=markers, marker_colours=colours, joints=joints)
    if motion.body_vertices is not None and motion.body_faces is not None:
        track.surface = _np(motion.body_vertices[k]).astype(np.float32)
        track.surface_faces = _np(motion.body_faces).astype(np.int64)
    elif motion.body_model == "procedural" and {"angles", "transl", "betas"} <= set(motion.body_params):
        track.skin = _procedural_skin(motion, k)
    else:
        track.surface, track.surface_faces = _joint_capsules(joints)
    return track


def _object_centre(motion) -> np.ndarray:
    """``(3,)`` centre of the object's bounding box (mesh, else points); the last pelvis without
    an object."""
    for key in ("object_vertices", "object_points"):
        v = _np(getattr(motion, key))
        if v is not None and len(v):
            return 0.5 * (v.min(0) + v.max(0))
    return _np(motion.joints[0, -1, 0]).astype(np.float64)


def _grasping_side(motion) -> str:
    """``"right"`` or ``"left"``: the motion's ``metadata["hand"]``, else the hand whose markers
    have more contact at the grasp (right on a tie)."""
    hand = motion.metadata.get("hand") if isinstance(motion.metadata, dict) else None
    if hand in ("right", "left"):
        return hand
    from graspgen.body.markers import load_marker_set

    ms = load_marker_set("f15_p22")
    contact = _np(motion.marker_contact).astype(np.float64)
    if contact.shape[-1] != len(ms):
        return "right"
    right = contact[:, ms.groups["right_hand"].numpy()].sum()
    left = contact[:, ms.groups["left_hand"].numpy()].sum()
    return "left" if left > right else "right"


def _approach(motion) -> np.ndarray:
    """Unit horizontal direction from the start pelvis to the object (the way the person faces
    at the grasp when it hardly walks)."""
    joints = _np(motion.joints[0]).astype(np.float64)
    approach = _object_centre(motion) - joints[0, 0]
    approach[2] = 0
    if np.linalg.norm(approach) < 0.2:
        approach = body_forward(joints[-1])
    return approach / max(np.linalg.norm(approach), 1e-9)


def _view_direction(motion) -> np.ndarray:
    """Unit vector from the scene towards the camera: from the grasping hand's side, a little in
    front of the person at the grasp, and from above."""
    approach = _approach(motion)
    right = np.cross(approach, [0.0, 0.0, 1.0])  # the person's right when facing the object
    side = right if _grasping_side(motion) == "right" else -right
    horizontal = math.cos(_CAMERA_AZIMUTH) * side + math.sin(_CAMERA_AZIMUTH) * approach
    return math.cos(_CAMERA_ELEVATION) * horizontal + math.sin(_CAMERA_ELEVATION) * np.array([0.0, 0.0, 1.0])


def _yaw(a: np.ndarray, b: np.ndarray) -> float:
    """The angle (radians, about +z) that turns horizontal direction ``b`` onto ``a``."""
    return math.atan2(a[1], a[0]) - math.atan2(b[1], b[0])


def _rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _node_name(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", label).strip("_") or "motion"


def _is_clip(motion) -> bool:
    meta = motion.metadata if isinstance(motion.metadata, dict) else {}
    return meta.get("source") == "dataset clip"


def _default_label(motion, m: int) -> str:
    if _is_clip(motion) and "clip" in motion.metadata:
        return f"clip_{motion.metadata['clip']}"
    return "generated" if m == 0 else f"motion_{m}"


def _normalise(motions, samples, labels) -> tuple[list, list[list[int]], list[str]]:
    """Motions as a list, each with its sample indices (checked) and a unique label."""
    single = not isinstance(motions, Sequence)
    motions = [motions] if single else list(motions)
    if not motions:
        raise ValueError("build_scene: no motion to show")
    if samples is None:
        samples = [None] * len(motions)
    elif single or (len(samples) and not isinstance(samples[0], Sequence | type(None))):
        samples = [samples] + [None] * (len(motions) - 1)
    if len(samples) != len(motions):
        raise ValueError(f"build_scene: {len(samples)} sample selections for {len(motions)} motions")
    labels = list(labels) if labels is not None else [_default_label(m, i) for i, m in enumerate(motions)]
    if len(labels) != len(motions):
        raise ValueError(f"build_scene: {len(labels)} labels for {len(motions)} motions")
    chosen = []
    for m, (motion, sel) in enumerate(zip(motions, samples, strict=True)):
        k = motion.num_samples
        sel = list(range(k)) if sel is None else [int(s) for s in sel]
        bad = [s for s in sel if not 0 <= s < k]
        if bad or not sel:
            which = bad[0] if bad else "(none)"
            raise ValueError(f"sample {which} out of range: motion {labels[m]!r} holds {k} samples (0..{k - 1})")
        chosen.append(sel)
    names, seen = [], set()
    for label in labels:
        name, n = _node_name(label), 1
        while name in seen:
            n += 1
            name = f"{_node_name(label)}_{n}"
        seen.add(name)
        names.append(name)
    return motions, chosen, names


def build_scene(
    motions,
    samples: Sequence[int] | Sequence[Sequence[int] | None] | None = None,
    labels: Sequence[str] | None = None,
    offset: float = 1.5,
) -> ViewerScene:
    """The viewer's content for one :class:`~graspgen.pipeline.GraspMotion` or several.

    Args:
        motions: a ``GraspMotion`` or a sequence of them (e.g. a generated motion and a recorded
            clip, :func:`clip_motion`).
        samples: which samples to show: ``None`` (all), a list of indices (of the first motion),
            or one list (or ``None``) per motion.
        labels: a label per motion (default ``"generated"``, ``"clip_<n>"``, ``"motion_<m>"``).
        offset: metres between the objects of motions side by side: motion m's group is turned
            about the vertical so that it walks towards its object from the same direction as the
            first motion, and moved so that its object stands ``m * offset`` to the screen-right
            of the first's (floors kept at z = 0).

    Returns:
        A :class:`ViewerScene` whose camera looks at everything from the first motion's grasping
        side (a 3/4 view from a little in front of the person at the grasp).

    Raises:
        ValueError: no motion, or a sample index out of range (names the motion and its count).
    """
    motions, chosen, names = _normalise(motions, samples, labels)
    several = len(motions) > 1
    view = _view_direction(motions[0])
    screen_right = np.cross(-view, [0.0, 0.0, 1.0])
    screen_right /= max(np.linalg.norm(screen_right), 1e-9)
    c0, a0 = _object_centre(motions[0]), _approach(motions[0])
    layers = []
    for m, (motion, sel, name) in enumerate(zip(motions, chosen, names, strict=True)):
        prefix = f"/{name}" if several else ""
        # Turned so that it approaches its object the way the first motion does, moved so that
        # its object stands m * offset to the screen-right of the first's, on the same floor.
        yaw = _yaw(a0, _approach(motion)) if m else 0.0
        shift = c0 + m * offset * screen_right - _rotation_z(yaw) @ _object_centre(motion)
        shift[2] = 0.0
        layer = MotionLayer(
            name=prefix,
            label=name,
            position=shift if several else np.zeros(3),
            fps=float(motion.fps),
            num_frames=motion.num_frames,
            tracks=[_track(motion, k, f"{prefix}/sample_{k}") for k in sel],
            yaw=yaw,
            recorded=_is_clip(motion),
        )
        if motion.object_vertices is not None and motion.object_faces is not None:
            layer.object_vertices = _np(motion.object_vertices).astype(np.float32)
            layer.object_faces = _np(motion.object_faces).astype(np.int64)
        elif motion.object_points is not None and len(motion.object_points):
            layer.object_points = _np(motion.object_points).astype(np.float32)
        if motion.support_vertices is not None and motion.support_faces is not None:
            layer.support_vertices = _np(motion.support_vertices).astype(np.float32)
            layer.support_faces = _np(motion.support_faces).astype(np.int64)
        layers.append(layer)
    fps = layers[0].fps
    num_frames = max(int(round((layer.num_frames - 1) * fps / layer.fps)) + 1 for layer in layers)
    lo, hi = _bounds(layers)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.5)
    # The bounding sphere a little inside the vertical field of view (the sphere over-estimates
    # the content, and the view is wider than high).
    distance = 0.9 * radius / math.sin(0.5 * CAMERA_FOV)
    extent = float(np.max(hi[:2] - lo[:2]))
    return ViewerScene(
        layers=layers,
        fps=fps,
        num_frames=num_frames,
        camera_position=centre + distance * view,
        camera_look_at=centre,
        floor_centre=np.array([centre[0], centre[1], 0.0]),
        floor_size=float(max(6.0, math.ceil(extent + 3.0))),
    )


def _bounds(layers: list[MotionLayer]) -> tuple[np.ndarray, np.ndarray]:
    """World bounding box ``(3,)``, ``(3,)`` of the joints of every frame (15 cm around them for
    the body), the objects and the supports."""
    pts = []
    for layer in layers:
        own = [t.joints.reshape(-1, 3) + d for t in layer.tracks for d in ((-0.15, -0.15, -0.15), (0.15, 0.15, 0.15))]
        own += [v for v in (layer.object_vertices, layer.object_points, layer.support_vertices) if v is not None]
        pts.append(ViewerScene.to_world(layer, np.concatenate(own)))
    pts = np.concatenate(pts)
    lo, hi = pts.min(0), pts.max(0)
    lo[2] = min(lo[2], 0.0)
    return lo, hi


# ---- dataset clips --------------------------------------------------------------------------


def _motion_cache_folder(cache_dir: Path) -> Path:
    """The ``grasp_motion`` (or ``motion``) cache folder of ``cache_dir``: the folder itself when
    it is one, else its ``grasp_motion/`` or ``motion/``."""
    if not cache_dir.is_dir():
        raise ValueError(f"{cache_dir}: no such cache folder")
    if (cache_dir / "manifest.json").is_file():
        return cache_dir
    for kind in ("grasp_motion", "motion"):
        if (cache_dir / kind / "manifest.json").is_file():
            return cache_dir / kind
    raise ValueError(
        f"{cache_dir}: not a graspgen motion cache (no manifest.json, and no grasp_motion/ or motion/ cache "
        "inside); write one with `graspgen synth` or `graspgen preprocess`"
    )


def clip_motion(cache_dir, clip: int):
    """Clip ``clip`` of a dataset cache as a one-sample :class:`~graspgen.pipeline.GraspMotion`.

    Args:
        cache_dir: a cache root written by ``graspgen synth`` / ``graspgen preprocess`` (its
            ``grasp_motion/`` is used, else ``motion/``), or such a cache folder itself.
        clip: index into its ``sequences.json``.

    Returns:
        A ``GraspMotion`` with K = 1: the clip's markers and joints; for a ``grasp_motion`` clip its
        object (the mesh ``<root>/objects/<name>.ply`` and points, posed as at the grasp frame,
        ``world = R @ v + t``) and the recorded marker/object contact of its end grasp when the
        sibling ``grasp_pose/`` cache holds that grasp (zeros otherwise). ``metadata`` has
        ``source = "dataset clip"``, ``cache``, ``clip`` and the ``sequence`` record (and
        ``warnings`` when the object could not be found).

    Raises:
        ValueError: not a cache folder, or ``clip`` out of range (names the folder and its
            number of clips); ``CacheFormatError`` (a ValueError) for a malformed cache.
    """
    import torch

    from graspgen.data.cache import GraspPoseCache, MotionCache
    from graspgen.pipeline.motion import GraspMotion

    folder = _motion_cache_folder(Path(cache_dir))
    cache = MotionCache.open(folder)
    n = len(cache.sequences)
    if isinstance(clip, bool) or not isinstance(clip, int | np.integer) or not 0 <= clip < n:
        raise ValueError(f"clip {clip} out of range: {folder} holds {n} clips" + (f" (0..{n - 1})" if n else ""))
    record = cache.sequences[clip]
    rows = slice(record["start"], record["start"] + record["length"])
    markers = np.array(cache.markers[rows], dtype=np.float32)
    joints = np.array(cache.joints[rows], dtype=np.float32)
    contact = np.zeros(markers.shape[1], np.float32)
    meta = {"source": "dataset clip", "cache": str(folder), "clip": int(clip), "sequence": dict(record)}
    extra: dict = {}
    points = np.zeros((0, 3), np.float32)
    object_contact = np.zeros(0, np.float32)
    name = record.get("object")
    if cache.kind == "grasp_motion" and name:
        g = int(record.get("grasp_frame", record["length"] - 1))
        rot = np.asarray(cache.object_rotation[rows][g], np.float64)
        transl = np.asarray(cache.object_transl[rows][g], np.float64)
        points, object_contact, mesh_path, contact, warning = _clip_object(folder, record, GraspPoseCache, contact)
        points = (points @ rot.T + transl).astype(np.float32)
        if warning:
            meta["warnings"] = [warning]
        if mesh_path is not None:
            import trimesh

            mesh = trimesh.load(mesh_path, force="mesh", process=False)
            extra["object_vertices"] = torch.from_numpy((np.asarray(mesh.vertices) @ rot.T + transl).astype(np.float32))
            extra["object_faces"] = torch.from_numpy(np.asarray(mesh.faces, np.int64))
    m, j = torch.from_numpy(markers)[None], torch.from_numpy(joints)[None]
    return GraspMotion(
        markers=m, joints=j, grasp_markers=m[:, -1], grasp_joints=j[:, -1],
        marker_contact=torch.from_numpy(contact)[None], object_contact=torch.from_numpy(object_contact)[None],
        object_points=torch.from_numpy(points), start_joints=j[0, 0], fps=cache.fps, metadata=meta, **extra,
    )  # fmt: skip


def _clip_object(folder: Path, record: dict, grasp_pose_cache, contact: np.ndarray):
    """The clip's object in its own frame: ``points (P, 3)``, ``object_contact (P,)``, the mesh
    path (``None`` when missing), the marker ``contact (143,)`` of its end grasp, and a warning
    (or ``None``)."""
    from graspgen.data.cache import CacheFormatError
    from graspgen.data.objects import load_object_table

    name = record["object"]
    try:
        table = load_object_table(folder, [name])
    except CacheFormatError as e:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.float32), None, contact, f"object {name!r}: {e}"
    points = np.asarray(table.points[0], np.float32)
    mesh = table.meshes[0] if table.meshes[0].is_file() else None
    object_contact = np.zeros(len(points), np.float32)
    pose_dir = folder.parent / "grasp_pose"
    if (pose_dir / "manifest.json").is_file():
        pose = grasp_pose_cache.open(pose_dir)
        hits = [i for i, g in enumerate(pose.grasps) if g.get("sequence") == record["name"]]
        if hits:
            contact = np.asarray(pose.marker_contact[hits[0]], np.float32)
            oc = np.asarray(pose.object_contact[hits[0]], np.float32)
            if oc.shape == object_contact.shape:
                object_contact = oc
    warning = None if mesh is not None else f"object {name!r}: mesh {table.meshes[0]} missing; showing its points"
    return points, object_contact, mesh, contact, warning
