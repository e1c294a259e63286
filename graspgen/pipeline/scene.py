"""Checks of a scene before any model runs: the object's size, its up axis, the floor, its height,
and a start body that stands inside it.

Pure functions of the object and the start pose (no model, no randomness): the command line runs
them right after reading the mesh, before loading a model, and :class:`graspgen.GraspPipeline`
runs them on every scene it is given. Each refusal is a :class:`SceneError` (a ``ValueError``)
whose message names what was read, what is supported, and how to fix it; each warning is
returned as a note (a string) for the caller to show.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from graspgen.geometry.surface import marker_to_object_distance
from graspgen.pipeline.placement import HEIGHT_MARGIN, object_height_warning

__all__ = [
    "FLOOR_TOLERANCE",
    "INSIDE_TOLERANCE",
    "MAX_SIZE_FACTOR",
    "MIN_OBJECT_SIZE",
    "TRAINING_OBJECT_SIZE",
    "ObjectBelowFloorError",
    "ObjectHeightError",
    "ObjectSizeError",
    "SceneError",
    "check_below_floor",
    "check_object_height",
    "check_object_size",
    "check_up_axis",
    "object_extents",
    "start_inside_object",
    "supported_heights",
]

TRAINING_OBJECT_SIZE: tuple[float, float] = (0.070, 0.271)
"""``(smallest, largest)`` largest side, metres, of the bounding boxes of the training objects:
the built-in synthetic objects (:func:`graspgen.synthetic.objects.make_object`, every kind at
the low and at the high end of each random draw; the shipped model is trained on them only)
span 7.0 cm (the smallest sphere) to 27.1 cm (the tallest bottle); GRAB's objects are about
5–30 cm too. ``tests/pipeline/test_scene.py`` recomputes it from the generator's meshes."""

MAX_SIZE_FACTOR = 2.5
"""Objects whose largest side exceeds this many times the largest training object's (0.68 m)
are refused: a grasp learned on 7–27 cm objects puts the body inside them."""

MIN_OBJECT_SIZE = 0.02
"""Metres; objects whose largest side is smaller are refused: a hand trained on 7–27 cm objects
has nothing to close around (a 1 cm cube, or a mesh in metres read with ``units="cm"``)."""

FLOOR_TOLERANCE = 0.02
"""Metres an object's lowest surface point may lie below the floor z = 0 (meshes resting on it
are rarely exact)."""

INSIDE_TOLERANCE = 0.01
"""Metres a start marker or joint must lie inside the object's surface to count as inside
(the distance to 2048 surface points reads a few millimetres off; a hand resting on the
object is not a body standing in it)."""


class SceneError(ValueError):
    """A scene the models cannot handle: the message says what was read and what is supported."""


class ObjectSizeError(SceneError):
    """The object's largest side is far outside the training objects' sizes."""


class ObjectHeightError(SceneError):
    """The object's centroid height is outside the heights the models support."""


class ObjectBelowFloorError(SceneError):
    """The object lies below the floor z = 0."""


def _array(x, what: str) -> np.ndarray:
    """numpy / torch / lists → a float64 array."""
    if isinstance(x, Tensor):
        return x.detach().cpu().double().numpy()
    try:
        return np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{what} must be a number, a numpy array or a tensor, got {type(x).__name__}") from e


def _vertices(obj, what: str = "object") -> np.ndarray:
    """A :class:`~graspgen.pipeline.objects.GraspObject` (its mesh vertices, else its points), a
    :class:`trimesh.Trimesh` or ``(N, 3)`` points → ``(N, 3)`` float64."""
    vertices = getattr(obj, "vertices", None)
    if vertices is None and hasattr(obj, "points"):
        vertices = obj.points
    v = _array(obj if vertices is None else vertices, what)
    if v.ndim != 2 or v.shape[-1] != 3 or len(v) == 0:
        raise ValueError(f"{what}: expected (N, 3) vertices or points with N > 0, got shape {v.shape}")
    return v


def object_extents(obj_or_extent) -> np.ndarray:
    """The ``(3,)`` sides (metres) of an object's axis-aligned bounding box.

    Args:
        obj_or_extent: a :class:`~graspgen.pipeline.objects.GraspObject`, a
            :class:`trimesh.Trimesh`, ``(N, 3)`` vertices or points, ``(3,)`` extents, or one
            number (the largest side).

    >>> object_extents([[0, 0, 0], [0.1, 0.2, 0.05]]).tolist()
    [0.1, 0.2, 0.05]
    """
    if not (hasattr(obj_or_extent, "vertices") or hasattr(obj_or_extent, "points")):
        x = _array(obj_or_extent, "object extent")
        if x.ndim == 0:
            return np.full(3, float(x))
        if x.shape == (3,):
            return x
    v = _vertices(obj_or_extent, "object extent")
    return v.max(0) - v.min(0)


def _cm(x: float) -> str:
    return f"{x * 100:.1f} cm"


def check_object_size(obj_or_extent, name: str = "object") -> str | None:
    """Refuse an object far outside the training objects' sizes, warn about one moderately
    outside them.

    The size is the largest side of the object's bounding box, compared with
    :data:`TRAINING_OBJECT_SIZE` ``(lo, hi)`` (7.0–27.1 cm).

    Args:
        obj_or_extent: anything :func:`object_extents` takes (world metres).
        name: the object's name for the message (a file name, ``"mug"``).

    Returns:
        ``None`` within ``[lo, hi]``; a note between :data:`MIN_OBJECT_SIZE` and ``lo`` or
        between ``hi`` and :data:`MAX_SIZE_FACTOR` × ``hi``.

    Raises:
        ObjectSizeError: the largest side exceeds ``MAX_SIZE_FACTOR × hi`` (0.68 m) or is
            below :data:`MIN_OBJECT_SIZE` (2 cm), or is not a finite number; the message names
            the size read and the training range and, when a mesh in centimetres or
            millimetres read as metres would explain it, says which ``--units`` to pass.

    >>> check_object_size(0.12) is None
    True
    >>> try:
    ...     check_object_size(10.5, "mug")
    ... except ObjectSizeError as e:
    ...     print(str(e).split("; ")[-1])
    it looks like centimetres: pass --units cm / units='cm' (it would be 10.5 cm)
    """
    extents = object_extents(obj_or_extent)
    size = float(extents.max())
    lo, hi = TRAINING_OBJECT_SIZE
    box = " × ".join(f"{e:.3g}" for e in extents)
    read = f"object {name}: largest side {size:.3g} m (bounding box {box} m)"
    training = f"the training objects' largest sides are {lo * 100:.1f}–{_cm(hi)}"
    if not np.isfinite(size):
        raise ObjectSizeError(f"object {name}: its bounding box {box} is not finite")
    if size > MAX_SIZE_FACTOR * hi or size < MIN_OBJECT_SIZE:
        if size > MAX_SIZE_FACTOR * hi:
            limit = MAX_SIZE_FACTOR * hi
            why = f"more than {MAX_SIZE_FACTOR:g}× the largest training object (refused above {limit:.2f} m)"
        else:
            why = f"smaller than {_cm(MIN_OBJECT_SIZE)} (refused: nothing for the hand to close around)"
        hint = "; check the mesh's units and scale (--units m|cm|mm / units=...)"
        for unit, scale in (("centimetres", 0.01), ("millimetres", 0.001)):
            if lo <= size * scale <= hi:
                short = "cm" if scale == 0.01 else "mm"
                hint = (
                    f"; it looks like {unit}: pass --units {short} / units='{short}' (it would be {_cm(size * scale)})"
                )
        raise ObjectSizeError(f"{read} is {why}; {training}{hint}")
    if size > hi:
        return f"{read} is larger than the training objects ({training}): the grasps may not fit it"
    if size < lo:
        return f"{read} is smaller than the training objects ({training}): the grasps may not fit it"
    return None


def check_up_axis(vertices) -> str | None:
    """A hint when a mesh looks y-up (as many exporters write it) rather than z-up.

    It looks y-up when it extends well below z = 0 (by more than :data:`FLOOR_TOLERANCE` and 5 %
    of its size) and either stands on y ≈ 0 (its lowest y is at least −5 % of its size: the
    floor of a y-up file) or is tallest along y.

    Args:
        vertices: ``(N, 3)`` mesh vertices or surface points (numpy or torch), as placed; or a
            :class:`~graspgen.pipeline.objects.GraspObject` / :class:`trimesh.Trimesh`.

    Returns:
        The hint (naming ``--up y`` / ``up='y'``), or ``None``.

    >>> check_up_axis([[-0.04, 0.0, -0.04], [0.04, 0.12, 0.04]]).split(": ")[-1]
    "pass --up y / up='y' to turn it z-up"
    >>> check_up_axis([[-0.04, -0.04, 0.0], [0.04, 0.04, 0.12]]) is None
    True
    """
    v = _vertices(vertices, "check_up_axis vertices")
    low, high = v.min(0), v.max(0)
    extents = high - low
    size = float(extents.max())
    slack = 0.05 * size
    below = float(low[2]) < -max(FLOOR_TOLERANCE, slack)
    stands_on_y = float(low[1]) >= -slack
    tallest_y = float(extents[1]) > 1.1 * max(float(extents[0]), float(extents[2]))
    if not (below and (stands_on_y or tallest_y)):
        return None
    why = f"its lowest y is {low[1]:.3f} m" if stands_on_y else f"it is tallest along y ({extents[1]:.3f} m)"
    return (
        f"it looks y-up ({why}, and it reaches z = {low[2]:.3f} m below the floor): "
        "pass --up y / up='y' to turn it z-up"
    )


def check_below_floor(obj, up_hint: str | None = None, tolerance: float = FLOOR_TOLERANCE) -> None:
    """Refuse an object whose lowest surface point lies more than ``tolerance`` below z = 0.

    Args:
        obj: a :class:`~graspgen.pipeline.objects.GraspObject` (its surface points) or
            ``(N, 3)`` points, world.
        up_hint: :func:`check_up_axis`'s hint for the same object, added to the message.

    Raises:
        ObjectBelowFloorError: with the lowest z, and the up-axis hint or how to place it.
    """
    points = _vertices(obj.points if hasattr(obj, "points") else obj, "check_below_floor points")
    lowest = float(points[:, 2].min())
    if lowest >= -tolerance:
        return
    fix = up_hint or (
        "place it with --object-position X Y Z / position=(x, y, z) (the bottom centre of its bounding box "
        "goes there, e.g. 0 0 0.8: on a 0.8 m table)"
    )
    raise ObjectBelowFloorError(
        f"the object lies below the floor (lowest surface point z = {lowest:.3f} m; the floor is z = 0, z-up); {fix}"
    )


def supported_heights(height_range: tuple[float, float], margin: float = HEIGHT_MARGIN) -> tuple[float, float]:
    """``(low − margin, high + margin)``: the object centroid heights (metres) the models support,
    from the training grasps' ``(low, high)`` (``BodyReference.object_height_range``) — the
    interval :func:`graspgen.pipeline.placement.object_height_warning` checks."""
    return float(height_range[0]) - margin, float(height_range[1]) + margin


def check_object_height(centroid_z: float, height_range: tuple[float, float], margin: float = HEIGHT_MARGIN) -> None:
    """Refuse an object whose centroid is outside the supported heights.

    The interval and its tolerance are :func:`~graspgen.pipeline.placement.object_height_warning`'s
    (:func:`supported_heights`): with the training range 0.60–1.20 m, 0.45–1.35 m pass.

    Args:
        centroid_z: the object centroid's height (metres, z-up).
        height_range: ``(low, high)`` centroid heights of the training grasps.

    Raises:
        ObjectHeightError: naming the height, the supported range and where it comes from, and
            that objects on the floor and on shelves above it are not supported yet.

    >>> check_object_height(0.85, (0.6, 1.2))
    >>> try:
    ...     check_object_height(0.05, (0.6, 1.2))
    ... except ObjectHeightError as e:
    ...     print(str(e).split(" (")[0])
    object centroid height 0.050 m is outside the supported 0.450–1.350 m
    """
    z = float(centroid_z)
    if object_height_warning(z, height_range, margin) is None:
        return
    lo, hi = supported_heights(height_range, margin)
    low, high = float(height_range[0]), float(height_range[1])
    where = "low: objects on the floor or on low tables" if z < lo else "high: objects on shelves above it"
    raise ObjectHeightError(
        f"object centroid height {z:.3f} m is outside the supported {lo:.3f}–{hi:.3f} m (the training grasps' "
        f"object heights {low:.3f}–{high:.3f} m ± {margin:.3f} m); too {where} are not supported yet. Put it "
        f"at {lo:.2f}–{hi:.2f} m, e.g. on a table with --object-position X Y Z / position=(x, y, z) (the bottom "
        "centre of its bounding box goes there; 0 0 0.8: a 0.8 m table)"
    )


def _poses(x, size: int, what: str) -> Tensor | None:
    """``(size, 3)`` or ``(S, size, 3)`` → ``(S, size, 3)`` float32 CPU; ``None`` stays."""
    if x is None:
        return None
    t = torch.as_tensor(_array(x, what), dtype=torch.float32)
    if t.dim() not in (2, 3) or t.shape[-2:] != (size, 3):
        raise ValueError(f"{what} must be ({size}, 3) or (S, {size}, 3), got shape {tuple(t.shape)}")
    return t if t.dim() == 3 else t[None]


def start_inside_object(obj, start_joints, start_markers=None, tolerance: float = INSIDE_TOLERANCE) -> str | None:
    """Say so when a start body stands inside the object.

    A marker or joint is inside when it lies inside the object's bounding box and more than
    ``tolerance`` behind the surface, by its signed distance to the nearest surface point
    (:func:`graspgen.geometry.surface.marker_to_object_distance`, with the points' outward
    normals; the box keeps a far point that a concave object's normals misjudge out).

    Args:
        obj: a :class:`~graspgen.pipeline.objects.GraspObject` (world).
        start_joints: ``(S, 22, 3)`` or ``(22, 3)`` world, or ``None`` (markers only).
        start_markers: ``(S, 143, 3)`` or ``(143, 3)`` world, or ``None``.
        tolerance: metres inside the surface before a point counts.

    Returns:
        ``None``, or a message naming how many markers and joints are inside and how deep, in
        the start pose with the most of them.

    Raises:
        ValueError: neither joints nor markers, or wrong shapes.
    """
    joints = _poses(start_joints, 22, "start_joints")
    markers = _poses(start_markers, 143, "start_markers")
    parts = [("start markers", markers), ("start joints", joints)]
    parts = [(what, x) for what, x in parts if x is not None]
    if not parts:
        raise ValueError("start_inside_object needs start_joints (S, 22, 3) or start_markers (S, 143, 3)")
    starts = {len(x) for _, x in parts}
    if len(starts) != 1:
        raise ValueError(f"start_joints and start_markers must have the same S, got {sorted(starts)}")
    points = obj.points.detach().cpu().float()
    normals = obj.normals.detach().cpu().float()
    box = torch.from_numpy(_vertices(obj)).float()
    low, high = box.amin(0), box.amax(0)
    counts, depths = [], []
    for _, x in parts:
        s = len(x)
        d = marker_to_object_distance(x, points.expand(s, -1, -1), normals.expand(s, -1, -1))  # (S, N)
        in_box = ((x >= low) & (x <= high)).all(-1)
        inside = in_box & (d < -tolerance)
        counts.append(inside.sum(1))
        depths.append(torch.where(inside, -d, torch.zeros_like(d)).amax(1))
    total = torch.stack(counts).sum(0)  # (S,)
    worst = int(total.argmax())
    if int(total[worst]) == 0:
        return None
    found = [
        f"{int(c[worst])} of {x.shape[1]} {what}" for (what, x), c in zip(parts, counts, strict=True) if int(c[worst])
    ]
    depth = max(float(d[worst]) for d in depths)
    which = f" (start pose {worst} of {len(total)})" if len(total) > 1 else ""
    name = getattr(obj, "name", "object")
    label = "the object" if name == "object" else f"the object {name}"
    return (
        f"the start body stands inside {label}{which}: {' and '.join(found)} are more than "
        f"{_cm(tolerance)} inside its surface, up to {_cm(depth)} deep; start farther away from it "
        "(--start-distance / distance=) or move the object"
    )
