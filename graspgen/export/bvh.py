"""BVH export of a generated motion's body skeleton, for Blender, MotionBuilder and other mocap tools.

The file holds the 22 SMPL-X body joints (:data:`graspgen.body.joints.JOINT_NAMES`, hierarchy
:data:`~graspgen.body.joints.JOINT_PARENTS`, written depth first: :data:`BVH_JOINT_ORDER`, ``pelvis,
left_hip, left_knee, ...``) of the procedural body (:mod:`graspgen.body.procedural`), posed by its
own parameters (``body_params`` ``angles``/``transl``/``betas``), or of SMPL-X when its rest joints
are given (:func:`bvh_from_smplx`). The finger joints are not in the file (nor SMPL-X's jaw and
eyes): their rotations are dropped, and each wrist ends in an ``End Site``. BVH has no comment syntax
that readers accept (Blender's and bvhio's want ``HIERARCHY`` on the first line and nothing but
numbers after ``Frame Time``), so the file itself says nothing about this.

Skeleton (procedural body):

- ``OFFSET``: the body's own rest offsets for its shape (:meth:`ProceduralBody.scaled_offsets`);
  the root's is ``0 0 0`` and its position channels carry the pelvis' world position (its rest
  height plus ``transl``). The rest pose (all rotations zero) is the procedural T-pose.
- ``End Site`` of the leaf joints: the head's and feet's at the far tip of their skin capsule (top of
  the head, tip of the toes), the wrists' at the middle-finger knuckle.
- ``CHANNELS``: ``Xposition Yposition Zposition`` and three rotation channels for the root, three
  rotation channels for every other joint; angles in degrees. BVH composes the rotation channels
  left to right: ``Zrotation Yrotation Xrotation`` is ``M = Rz(z) · Ry(y) · Rx(x)``, exactly the
  procedural body's ``R = Rz(γ) · Ry(β) · Rx(α)`` (the default with ``up="z"``: the channels are
  the stored angles). With ``up="y"`` the default is ``Zrotation Xrotation Yrotation`` (``"ZXY"``):
  the body's heading, a turn about y, is then the last channel and stays smooth through any turn,
  where ZYX would put it on the middle channel and lock at a quarter turn. ``rotation_order``
  writes any permutation (:func:`euler_channels` decomposes the rotations again).

Axes (``up``):

- ``"y"`` (default; what BVH tools expect): graspgen's z-up world turned y-up by
  ``C: (x, y, z) ↦ (x, z, −y)`` (as :func:`graspgen.export.write_scene_glb`). Offsets become ``C·o``,
  the root position ``C·p`` and each local rotation ``C·R·Cᵀ``, decomposed again into Euler angles
  (chosen continuous over the frames), so every joint's world position is exactly ``C`` times
  graspgen's. Blender's importer with its default axes (Forward −Z, Up Y) maps it back to graspgen's
  frame: the motion lands where graspgen's world has it, object and support included.
- ``"z"``: graspgen's frame as it is; with the default order the rotation channels are the
  procedural angles themselves. Import into Blender with Forward Y, Up Z.

``scale`` multiplies every length: 1 writes metres (Blender's unit), 100 centimetres (what
MotionBuilder assumes). ``Frame Time`` is ``1 / fps``. Numbers: lengths with 6 decimals (more below
``scale`` 1), angles with 4, which keeps the joints within a few µm of graspgen's.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import torch

from graspgen._files import atomic_write_text
from graspgen.body.joints import JOINT_NAMES, JOINT_PARENTS, NUM_JOINTS
from graspgen.geometry.rotations import euler_to_matrix

__all__ = [
    "bvh_from_procedural",
    "bvh_from_smplx",
    "bvh_text",
    "write_bvh",
    "euler_channels",
    "BVH_JOINT_ORDER",
    "SMPLX_END_LENGTHS",
    "Y_UP",
]

#: ``(3, 3)`` z-up → y-up: ``(x, y, z) ↦ (x, z, −y)``.
Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_CHILDREN = {j: [c for c in range(NUM_JOINTS) if JOINT_PARENTS[c] == j] for j in range(NUM_JOINTS)}


def _depth_first(j: int = 0) -> list[int]:
    return [j] + [d for c in _CHILDREN[j] for d in _depth_first(c)]


#: Indices into :data:`JOINT_NAMES` in the order the joints (and their channels) appear in the file.
BVH_JOINT_ORDER: tuple[int, ...] = tuple(_depth_first())
_LENGTH_DECIMALS, _ANGLE_DECIMALS = 6, 4


def _np64(x, what: str) -> np.ndarray:
    try:
        return np.asarray(x.detach().cpu().numpy() if hasattr(x, "detach") else x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: expected a numeric array ({e})") from e


def _end_sites(body, off: np.ndarray, height: float) -> dict[int, np.ndarray]:
    """``{leaf joint: (3,) end offset}`` in the joint's rest frame (metres, z-up) for one body."""
    from graspgen.body.procedural import ALL_JOINT_NAMES

    index = {n: i for i, n in enumerate(ALL_JOINT_NAMES)}
    bones = body.capsule_bones.numpy()
    start, end = body.capsule_start.double().numpy(), body.capsule_end.double().numpy()
    radius = body.capsule_radius.double().numpy()
    sites = {}
    for leaf in (j for j in range(NUM_JOINTS) if not _CHILDREN[j]):
        name = JOINT_NAMES[leaf]
        if name.endswith("_wrist"):  # the middle finger's knuckle, where the hand's main axis ends
            sites[leaf] = off[index[name.replace("wrist", "middle1")]]
        else:  # head, feet: the far tip of the bone's one skin capsule
            (c,) = np.flatnonzero(bones == leaf)
            axis = end[c] - start[c]
            sites[leaf] = (end[c] + radius[c] * axis / np.linalg.norm(axis)) * height
    return sites


def _zyx(m: np.ndarray) -> np.ndarray:
    """``(T, J, 3, 3)`` rotations → ``(T, J, 3)`` radians ``(x, y, z)`` with ``m = Rz(z)·Ry(y)·Rx(x)``,
    continuous over T: of the two solutions and their 2π shifts, the one nearest the previous frame;
    at gimbal lock (``|y| = 90°``, only ``x ± z`` defined) ``z`` stays the previous frame's."""
    cos_y = np.hypot(m[..., 0, 0], m[..., 1, 0])
    ys = np.arctan2(-m[..., 2, 0], cos_y)
    free = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    locked = cos_y < 1e-9
    out = np.empty(m.shape[:-1])
    for t in range(len(m)):
        y = ys[t]
        z = np.where(locked[t], 0.0 if t == 0 else out[t - 1, :, 2], free[t])
        # x from Rx(x) = (Rz(z)·Ry(y))ᵀ·m, exact also near the lock, where z alone is ill-defined
        axis = np.stack([np.cos(z) * np.sin(y), np.sin(z) * np.sin(y), np.cos(y)], -1)  # Rz·Ry's 3rd column
        x = np.arctan2((axis * m[t, :, :, 1]).sum(-1), (axis * m[t, :, :, 2]).sum(-1))
        first = np.stack([x, y, z], -1)
        if t == 0:
            out[t] = first
            continue
        other = np.stack([x + math.pi, math.pi - y, z + math.pi], -1)  # the same rotation
        prev = out[t - 1]
        cands = [c + 2 * math.pi * np.round((prev - c) / (2 * math.pi)) for c in (first, other)]
        pick = np.abs(cands[1] - prev).sum(-1) < np.abs(cands[0] - prev).sum(-1)
        out[t] = np.where(pick[:, None], cands[1], cands[0])
    return out


def euler_channels(m: np.ndarray, order: str = "ZYX") -> np.ndarray:
    """BVH rotation channel values: ``(T, J, 3, 3)`` rotations → ``(T, J, 3)`` degrees in the channel
    order, ``m = R_a(v0) · R_b(v1) · R_c(v2)`` for ``order = "abc"`` (BVH composes the channels left
    to right), continuous over T.

    Any order reduces to Z-Y-X: the signed axis permutation ``P`` (``e_a → z, e_b → ±y, e_c → x``,
    a proper rotation) turns ``R_a(v0) · R_b(v1) · R_c(v2)`` into ``Rz(v0) · Ry(±v1) · Rx(v2)``.
    """
    order = order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation order must be a permutation of 'XYZ' (e.g. 'ZYX', 'ZXY'), got {order!r}")
    a, b, c = ("XYZ".index(ch) for ch in order)
    p = np.zeros((3, 3))
    p[0, c] = p[1, b] = p[2, a] = 1.0
    sign = float(np.sign(np.linalg.det(p)))
    p[1] *= sign
    x, y, z = np.moveaxis(_zyx(p @ m @ p.T), -1, 0)
    return np.degrees(np.stack([z, sign * y, x], -1))


def _positive(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        f = math.nan
    if isinstance(v, bool) or not (math.isfinite(f) and f > 0):
        raise ValueError(f"{name} must be a positive number, got {v!r}")
    return f


DEFAULT_ORDER = {"y": "ZXY", "z": "ZYX"}


def _check_options(up: str, fps, scale, rotation_order) -> tuple[float, float, str]:
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    # y-up: heading is a turn about y, which ZYX would put on its middle channel (gimbal lock at a
    # quarter turn); ZXY keeps it on the last channel, smooth through any turn.
    order = (DEFAULT_ORDER[up] if rotation_order is None else str(rotation_order)).upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation_order must be a permutation of 'XYZ' (e.g. 'ZYX', 'ZXY'), got {rotation_order!r}")
    return _positive("fps", fps), _positive("scale", scale), order


def _checked(name: str, x, shape: tuple) -> np.ndarray:
    """``x`` as finite float64 of ``shape`` (``None``: any number T ≥ 1 of frames)."""
    a = _np64(x, name)
    if a.ndim != len(shape) or not a.size or any(n not in (None, m) for n, m in zip(shape, a.shape, strict=True)):
        want = ", ".join("T" if n is None else str(n) for n in shape) + ("," if len(shape) == 1 else "")
        raise ValueError(f"{name} must be ({want}), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} has non-finite values")
    return a


def _skeleton_bvh(
    local: np.ndarray,
    offsets: np.ndarray,
    sites: dict[int, np.ndarray],
    root: np.ndarray,
    rest_up: str,
    up: str,
    scale: float,
    order: str,
    fps: float,
) -> str:
    """The file of a 22-joint motion given in graspgen's units: ``local (T, 22, 3, 3)`` rotations
    (joint 0: rest frame → world z-up), ``offsets (22, 3)`` and end ``sites`` in the rest frame,
    whose up axis is ``rest_up``, and the pelvis' world positions ``root (T, 3)``.

    With ``W`` the world's turn to the file's axes and ``B`` the rest frame's, the file has offsets
    ``B·o``, root rotation ``W·R₀·Bᵀ``, joint rotations ``B·R·Bᵀ`` and root position ``W·p``; joint
    ``j``'s world position ``p_parent + G_parent·o`` becomes ``W`` times graspgen's.
    """
    w = Y_UP if up == "y" else np.eye(3)
    b = {("z", "y"): Y_UP, ("z", "z"): np.eye(3), ("y", "y"): np.eye(3), ("y", "z"): Y_UP.T}[rest_up, up]
    turned = b @ local @ b.T
    turned[:, 0] = w @ local[:, 0] @ b.T
    channels = euler_channels(turned, order)
    sites = {j: scale * (b @ s) for j, s in sites.items()}
    return _bvh_text(scale * offsets @ b.T, sites, scale * root @ w.T, channels, order, fps, scale)


def bvh_from_procedural(
    angles, transl, betas, fps: float = 30.0, *, up: str = "y", scale: float = 1.0, rotation_order: str | None = None
) -> str:
    """The BVH text of one procedural-body motion (module docstring: skeleton, axes, units).

    Args:
        angles: ``(T, 52, 3)`` the procedural body's Euler angles ``(α, β, γ)`` in radians (joint 0:
            global orientation; the 30 finger joints are dropped).
        transl: ``(T, 3)`` pelvis displacement from its rest position (metres, z-up).
        betas: ``(4,)`` the body's shape.
        fps: frames per second (``Frame Time`` = 1 / fps).
        up: ``"y"`` (y-up, the BVH norm) or ``"z"`` (graspgen's frame).
        scale: length unit factor (1 = metres, 100 = centimetres).
        rotation_order: the rotation channels' order, any permutation of ``"XYZ"``
            (:func:`euler_channels`); default (``None``) ``"ZXY"`` for ``up="y"`` (the heading on
            the last channel, smooth through turns), ``"ZYX"`` for ``up="z"`` (the procedural angles).

    Returns:
        The file's text (``HIERARCHY`` ... ``MOTION`` with T frame lines), ending in a newline.

    Raises:
        ValueError: wrong shapes, non-finite values, ``up`` not ``"y"``/``"z"``, ``fps`` or ``scale``
            not positive, an unknown ``rotation_order``.
    """
    from graspgen.body.procedural import NUM_ALL_JOINTS, NUM_SHAPE_PARAMS, ProceduralBody

    a = _checked("angles", angles, (None, NUM_ALL_JOINTS, 3))
    tr = _checked("transl", transl, (len(a), 3))
    b = _checked("betas", betas, (NUM_SHAPE_PARAMS,))
    fps, scale, order = _check_options(up, fps, scale, rotation_order)

    body = ProceduralBody()
    with torch.no_grad():
        off_t, _, height_t = body.scaled_offsets(torch.from_numpy(b)[None], 1)
        pelvis_z = float(body.rest_pelvis_height(torch.from_numpy(b)[None])[0])
    off, height = off_t[0, :NUM_JOINTS].double().numpy(), float(height_t[0])
    sites = _end_sites(body, off_t[0].double().numpy(), height)
    root = tr + np.array([0.0, 0.0, pelvis_z])  # the pelvis' world position
    a = a[:, :NUM_JOINTS]
    if up == "z" and order == "ZYX":  # the procedural angles are these channels already: (γ, β, α)
        return _bvh_text(scale * off, {j: scale * s for j, s in sites.items()}, scale * root,
                         np.degrees(a[..., ::-1]), order, fps, scale)  # fmt: skip
    local = euler_to_matrix(torch.from_numpy(a)).numpy()
    return _skeleton_bvh(local, off, sites, root, "z", up, scale, order, fps)


#: End Sites of the SMPL-X skeleton: along the leaf bone's rest direction, this far (metres).
SMPLX_END_LENGTHS = {"head": 0.2, "left_foot": 0.05, "right_foot": 0.05, "left_wrist": 0.09, "right_wrist": 0.09}


def bvh_from_smplx(
    global_orient,
    body_pose,
    transl,
    rest_joints,
    fps: float = 30.0,
    *,
    up: str = "y",
    scale: float = 1.0,
    rotation_order: str | None = None,
) -> str:
    """The BVH text of one SMPL-X motion's 22 body joints (hands, jaw and eyes dropped).

    SMPL-X poses its joints rigidly about its rest joints (``p_child = p_parent + G_parent ·
    (J_child − J_parent)``, the pelvis at ``J_pelvis + transl``), so the file's offsets are the rest
    joints' differences in the model's own frame (y-up: with ``up="y"`` the rest pose stands upright
    facing +z, the BVH norm), the rotations the axis-angle poses, the root position
    ``J_pelvis + transl``. End Sites lie along each leaf bone's rest direction,
    :data:`SMPLX_END_LENGTHS` far.

    Args:
        global_orient: ``(T, 3)`` root axis-angle (model frame → graspgen's z-up world).
        body_pose: ``(T, 63)`` or ``(T, 21, 3)`` axis-angle of joints 1–21.
        transl: ``(T, 3)`` metres.
        rest_joints: ``(22, 3)`` the model's rest joints for this motion's betas (zero pose, zero
            transl), e.g. ``SMPLXBody(model_dir)(torch.zeros(1, 3), torch.zeros(1, 63),
            betas=betas[None]).joints[0]``.
        fps, up, scale, rotation_order: as :func:`bvh_from_procedural`.

    Raises:
        ValueError: wrong shapes, non-finite values or bad options.
    """
    from graspgen.geometry.rotations import axis_angle_to_matrix

    go = _checked("global_orient", global_orient, (None, 3))
    bp = _np64(body_pose, "body_pose")
    bp = _checked(
        "body_pose", bp.reshape(len(bp), 21, 3) if bp.ndim == 2 and bp.shape[1] == 63 else bp, (len(go), 21, 3)
    )
    tr = _checked("transl", transl, (len(go), 3))
    rest = _checked("rest_joints", rest_joints, (NUM_JOINTS, 3))
    fps, scale, order = _check_options(up, fps, scale, rotation_order)

    offsets = rest - rest[list((0,) + JOINT_PARENTS[1:])]
    offsets[0] = 0.0
    sites = {}
    for name, length in SMPLX_END_LENGTHS.items():
        j = JOINT_NAMES.index(name)
        bone = offsets[j]
        sites[j] = length * bone / max(float(np.linalg.norm(bone)), 1e-9)
    local = axis_angle_to_matrix(torch.from_numpy(np.concatenate([go[:, None], bp], 1))).numpy()
    return _skeleton_bvh(local, offsets, sites, rest[0] + tr, "y", up, scale, order, fps)


def _bvh_text(
    offsets: np.ndarray,
    sites: dict[int, np.ndarray],
    root: np.ndarray,
    channels: np.ndarray,
    order: str,
    fps: float,
    scale: float,
) -> str:
    """Format the file: ``offsets (22, 3)``, end ``sites`` ``{leaf: (3,)}``, ``root (T, 3)`` positions
    and ``channels (T, 22, 3)`` degrees in ``order``, all in the file's axes and units already."""
    # more decimals for units above a metre (scale < 1), so lengths stay exact to ~1 µm
    ld = _LENGTH_DECIMALS + max(0, math.ceil(-math.log10(scale)))

    def vec(v) -> str:
        return " ".join(f"{x:.{ld}f}" for x in np.round(v, ld) + 0.0)  # + 0.0: no "-0.000000"

    rotations = " ".join(f"{ch}rotation" for ch in order)
    lines = ["HIERARCHY"]

    def joint(j: int, depth: int) -> None:
        pad = "  " * depth
        if j == 0:
            lines.extend([f"ROOT {JOINT_NAMES[j]}", "{", f"  OFFSET {vec(np.zeros(3))}"])
            lines.append(f"  CHANNELS 6 Xposition Yposition Zposition {rotations}")
        else:
            lines.extend([f"{pad}JOINT {JOINT_NAMES[j]}", f"{pad}{{", f"{pad}  OFFSET {vec(offsets[j])}"])
            lines.append(f"{pad}  CHANNELS 3 {rotations}")
        for child in _CHILDREN[j]:
            joint(child, depth + 1)
        if not _CHILDREN[j]:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {vec(sites[j])}", f"{pad}  }}"])
        lines.append(f"{pad}}}")

    joint(0, 0)
    t = len(root)
    lines.extend(["MOTION", f"Frames: {t}", f"Frame Time: {1.0 / fps:.8f}"])
    rot = channels[:, list(BVH_JOINT_ORDER)].reshape(t, -1)
    values = np.concatenate([np.round(root, ld), np.round(rot, _ANGLE_DECIMALS)], axis=1) + 0.0
    row = " ".join([f"%.{ld}f"] * 3 + [f"%.{_ANGLE_DECIMALS}f"] * rot.shape[1])
    lines.extend(row % tuple(v) for v in values)
    return "\n".join(lines) + "\n"


_HOW = (
    "Generate it with `graspgen generate --body procedural` (the default), or fit the procedural body to its "
    "markers (`graspgen fit-body` without --smplx-dir, or graspgen.fitting.fit_procedural) and pass the fit's "
    "angles/transl/betas to graspgen.export.bvh.bvh_from_procedural."
)


def _sample_params(motion, k: int, rest_joints) -> dict[str, np.ndarray]:
    """Sample ``k``'s body parameters (numpy), checked: the procedural ``angles``/``transl``/``betas``
    or the SMPL-X ``global_orient``/``body_pose``/``transl`` plus ``rest_joints``."""
    n = motion.num_samples
    if not (isinstance(k, int | np.integer) and 0 <= k < n):
        raise ValueError(f"sample k={k!r} out of range: the motion has {n} samples (k = 0 .. {n - 1})")
    model, params = motion.body_model, getattr(motion, "body_params", None) or {}
    need = {"procedural": ("angles", "transl", "betas"), "smplx": ("global_orient", "body_pose", "transl")}
    if model not in need:
        what = "no body (marker-only)" if model is None else f"body_model {model!r}"
        raise ValueError(
            f"BVH export needs a body's parameters (body_model 'procedural'); this motion has {what}. {_HOW}"
        )
    missing = [name for name in need[model] if name not in params]
    if missing:
        raise ValueError(f"the motion's body_params (body_model {model!r}) lack {missing}, needed for BVH export")
    if model == "smplx" and rest_joints is None:
        raise ValueError(
            "an SMPL-X motion needs rest_joints=(22, 3), the model's rest joints for sample k's betas: "
            "SMPLXBody(model_dir)(torch.zeros(1, 3), torch.zeros(1, 63), betas=motion.body_params['betas'][k][None])"
            f".joints[0] (or export the procedural body: {_HOW})"
        )
    out = {name: _np64(params[name][k], f"body_params[{name!r}]") for name in need[model]}
    if model == "smplx":
        out["rest_joints"] = rest_joints
    return out


def bvh_text(
    motion,
    k: int = 0,
    *,
    up: str = "y",
    scale: float = 1.0,
    fps: float | None = None,
    rotation_order: str | None = None,
    rest_joints=None,
) -> str:
    """The BVH text of sample ``k`` of a :class:`~graspgen.pipeline.GraspMotion`: with the
    procedural body :func:`bvh_from_procedural`, with SMPL-X (``rest_joints (22, 3)`` given)
    :func:`bvh_from_smplx`; ``fps`` defaults to the motion's.

    Raises:
        ValueError: ``k`` out of range, a motion without body parameters (marker-only: the message
            says how to get them), SMPL-X without ``rest_joints``, or bad options.
    """
    p = _sample_params(motion, k, rest_joints)
    options = {"up": up, "scale": scale, "rotation_order": rotation_order}
    fps = float(motion.fps) if fps is None else fps
    if motion.body_model == "smplx":
        return bvh_from_smplx(p["global_orient"], p["body_pose"], p["transl"], p["rest_joints"], fps, **options)
    return bvh_from_procedural(p["angles"], p["transl"], p["betas"], fps, **options)


def write_bvh(
    path: str | os.PathLike,
    motion,
    k: int = 0,
    *,
    up: str = "y",
    scale: float = 1.0,
    fps: float | None = None,
    rotation_order: str | None = None,
    rest_joints=None,
) -> Path:
    """Write :func:`bvh_text` of sample ``k`` to ``path`` (atomically); returns the path.

    Raises:
        ValueError: ``path`` does not end in ``.bvh``, or as :func:`bvh_text`.
    """
    path = Path(path)
    if path.suffix.lower() != ".bvh":
        raise ValueError(f"{path}: a BVH file ends in .bvh")
    text = bvh_text(motion, k, up=up, scale=scale, fps=fps, rotation_order=rotation_order, rest_joints=rest_joints)
    return atomic_write_text(path, text)
