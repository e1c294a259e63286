"""Pictures and videos of bodies, objects and motions, drawn by a small numpy rasteriser.

The body is a capsule surface on the 22 joints with hands built from the markers (finger
chains and palm), the object a shaded mesh (or splats for a point cloud), the support it stands
on (a table, a shelf: ``support_vertices``/``support_faces``) a solid greyish-wood mesh, contact
markers are coloured grey → red by probability, and a floor grid at z = 0 gives scale. Every
function takes plain arrays (numpy or tensors) in world coordinates, metres, z-up, and writes
files atomically (a temp file in the same folder renamed into place).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from pathlib import Path

import numpy as np

from graspgen._files import atomic_path
from graspgen.viz import shapes
from graspgen.viz.raster import Backdrop, Camera, FrameBuffer, finish, fit_camera

__all__ = [
    "Camera",
    "scene_camera",
    "hand_camera",
    "render_frame",
    "render_pose",
    "render_grid",
    "render_grasps",
    "render_motion_strip",
    "render_motion_video",
]

_SUPERSAMPLE = 2
_AZIMUTH, _ELEVATION = 35.0, 18.0  # default view: the body's right side, a little from the front and above
_FOV = 35.0
# The support is framed only where it is near the body and the object (metres beyond their
# horizontal extent, and above their top): a 1.2 m table shows whole, a large room mesh does not
# pull the camera away from the person.
_SUPPORT_REACH, _SUPPORT_ABOVE = 0.5, 0.3


def _np(x) -> np.ndarray | None:
    if x is None:
        return None
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.float64)


def _faces(x) -> np.ndarray | None:
    if x is None:
        return None
    if hasattr(x, "detach"):
        x = x.detach().cpu().numpy()
    return np.asarray(x, dtype=np.int64)


def _support(name: str, vertices, faces) -> tuple[np.ndarray, np.ndarray] | None:
    """``(vertices (V, 3), faces (F, 3))`` of a support mesh, or ``None`` without one."""
    if vertices is None and faces is None:
        return None
    if vertices is None or faces is None:
        raise ValueError(f"{name}: support_vertices and support_faces go together, got only one of them")
    v, f = _np(vertices), _faces(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"{name}: support_vertices must have shape (V, 3) with V > 0, got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0 or f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{name}: support_faces must be (F, 3) indices into the {len(v)} support vertices")
    return v, f


def _near_support(support: tuple[np.ndarray, np.ndarray] | None, content: np.ndarray) -> np.ndarray | None:
    """Points of the support's surface ``(N, 3)`` within :data:`_SUPPORT_REACH` (horizontally)
    of the ``content (M, 3)`` box and at most :data:`_SUPPORT_ABOVE` above it: the part to frame."""
    if support is None:
        return None
    pts = _surface_points(*support, n=3000)
    lo, hi = content.min(0), content.max(0)
    keep = np.all((pts[:, :2] >= lo[:2] - _SUPPORT_REACH) & (pts[:, :2] <= hi[:2] + _SUPPORT_REACH), 1)
    keep &= pts[:, 2] <= hi[2] + _SUPPORT_ABOVE
    return pts[keep] if keep.any() else None


def _check_any(name: str, *arrays) -> None:
    if all(a is None for a in arrays):
        raise ValueError(f"{name} needs at least one of joints, markers, object_vertices, object_points")


def _subsample(points: np.ndarray | None, n: int = 3000) -> np.ndarray | None:
    if points is None:
        return None
    p = points.reshape(-1, 3)
    return p[:: max(1, len(p) // n)]


def _horizontal(v: np.ndarray) -> np.ndarray | None:
    v = np.array([v[0], v[1], 0.0])
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else None


def _facing(joints: np.ndarray | None, markers: np.ndarray | None, target: np.ndarray | None) -> np.ndarray:
    """The horizontal direction the camera's view is set up around: at the last frame, between
    the way the body faces and the direction from the body to ``target`` (the object); +y
    without a body. ``joints``/``markers`` are ``(T, N, 3)``."""
    forward, pelvis = None, None
    if joints is not None:
        forward, pelvis = shapes.body_forward(joints[-1]), joints[-1, 0]
    elif markers is not None:
        pelvis = markers[-1].mean(0)
        if markers.shape[1] == 143:
            from graspgen.body.markers import load_marker_set

            ms = load_marker_set("f15_p22")
            forward = _horizontal(
                np.cross([0.0, 0.0, 1.0], markers[-1, ms.index("RFWT")] - markers[-1, ms.index("LFWT")])
            )
    to_target = None
    if target is not None and pelvis is not None and np.linalg.norm((target - pelvis)[:2]) > 0.1:
        to_target = _horizontal(target - pelvis)
    if forward is not None and to_target is not None:
        both = _horizontal(forward + to_target)
        return both if both is not None else forward
    for f in (forward, to_target):
        if f is not None:
            return f
    return np.array([0.0, 1.0, 0.0])


def _view_direction(facing: np.ndarray, azimuth: float, elevation: float) -> np.ndarray:
    """From the scene to the eye: ``azimuth`` degrees from the body's right towards its front."""
    right = np.cross(facing, [0.0, 0.0, 1.0])
    a, e = np.radians(azimuth), np.radians(elevation)
    return np.cos(e) * (np.cos(a) * right + np.sin(a) * facing) + np.sin(e) * np.array([0.0, 0.0, 1.0])


def _world_direction(azim: float, elev: float) -> np.ndarray:
    a, e = np.radians(azim), np.radians(elev)
    return np.array([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)])


def _content(joints, markers, verts, points) -> np.ndarray:
    arrays = []
    if joints is not None:
        j = joints.reshape(-1, 22, 3)
        up = j[:, 15] - j[:, 12]
        up /= np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)
        arrays += [j.reshape(-1, 3), j[:, 15] + 0.17 * up, j[:, [10, 11]].reshape(-1, 3) - [0, 0, 0.05]]
    for a in (markers, verts, points):
        if a is not None:
            arrays.append(_subsample(a, 6000))
    return np.concatenate(arrays)


def scene_camera(joints=None, markers=None, object_vertices=None, object_points=None, size=(480, 480),
                 azimuth: float | None = None, elevation: float | None = None, world_azimuth: float | None = None,
                 fov: float = _FOV, support_vertices=None, support_faces=None) -> Camera:  # fmt: skip
    """A camera framing body and object, looking at the scene centre.

    By default it stands on the body's right (the grasping hand), ``azimuth`` = 35° towards the
    front of the approach (body → object), ``elevation`` = 18° above the horizon;
    ``world_azimuth`` (degrees from +x, as matplotlib's ``azim``) fixes the direction in the world
    instead. Arrays may be one frame (``(N, 3)``) or a motion (``(T, N, 3)``): a motion is framed
    as a whole. A support (``support_vertices (V, 3)``, ``support_faces (F, 3)``) is framed where
    it lies within 0.5 m (horizontally) of body and object, so the view stays on them.
    """
    j, m = _np(joints), _np(markers)
    verts, pts = _np(object_vertices), _np(object_points)
    _check_any("scene_camera", j, m, verts, pts)
    j = None if j is None else j.reshape(-1, 22, 3)
    m = None if m is None else (m[None] if m.ndim == 2 else m)
    obj = verts if verts is not None else pts
    target = None if obj is None else 0.5 * (obj.reshape(-1, 3).min(0) + obj.reshape(-1, 3).max(0))
    elevation = _ELEVATION if elevation is None else elevation
    if world_azimuth is not None:
        direction = _world_direction(world_azimuth, elevation)
    else:
        direction = _view_direction(_facing(j, m, target), _AZIMUTH if azimuth is None else azimuth, elevation)
    w, h = size
    content = _content(j, m, verts, pts)
    near = _near_support(_support("scene_camera", support_vertices, support_faces), content)
    if near is not None:
        content = np.concatenate([content, near])
    return fit_camera(content, direction, fov=fov, aspect=w / h, margin=1.08)


def _occluders(joints: np.ndarray | None, markers: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Spheres ``(centres (N, 3), radii (N,))`` standing in for the body when scoring views."""
    if joints is None:
        own = set(shapes._hand_layout(side)["members"])
        idx = [i for i in range(len(markers)) if i not in own]
        return markers[idx], np.full(len(idx), 0.03)
    from graspgen.body.joints import JOINT_PARENTS

    c, r = [joints[15] + 0.05 * (joints[15] - joints[12])], [0.1]
    for child, parent in enumerate(JOINT_PARENTS):
        if parent < 0:
            continue
        radius = shapes._LIMBS.get(child, (0.12, 0.12))[1]
        for t in np.linspace(0, 1, 6):
            c.append(joints[parent] + t * (joints[child] - joints[parent]))
            r.append(radius)
    return np.array(c), np.array(r)


def _view_candidates() -> np.ndarray:
    dirs = [_world_direction(a, e) for e in (20.0, 42.0, 65.0) for a in range(0, 360, 30)]
    return np.array(dirs)


def _surface_points(vertices: np.ndarray, faces: np.ndarray, n: int = 4000) -> np.ndarray:
    """``n`` points spread over a mesh's surface (area-weighted, fixed seed) plus its vertices."""
    tri = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if area.sum() <= 0:
        return vertices
    rng = np.random.default_rng(0)
    pick = rng.choice(len(faces), size=n, p=area / area.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    t = tri[pick]
    pts = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return np.concatenate([pts, _subsample(vertices, 4000)])


def hand_camera(markers, joints=None, object_vertices=None, object_points=None, size=(480, 480), side: str = "R",
                marker_contact=None, object_faces=None, fov: float = _FOV, reach: float = 0.16,
                support_vertices=None, support_faces=None) -> Camera:  # fmt: skip
    """A close-up of one hand (``"R"`` or ``"L"``) and the part of the object within ``reach``
    metres of it, from the direction (of 36 around the hand, 20°–65° above the horizon) that
    leaves most of the hand's markers unhidden by the object, the body and the support
    (``support_vertices (V, 3)``, ``support_faces (F, 3)``, its part within 0.4 m of the hand;
    contact markers count three times), favouring views from above."""
    m, j = _np(markers), _np(joints)
    if m is None or m.shape != (143, 3):
        raise ValueError("hand_camera needs markers of shape (143, 3)")
    contact = _np(marker_contact)
    hand = shapes.hand_points(m, j, side)
    centre = hand.mean(0)
    lay = shapes._hand_layout(side)
    members = lay["members"]
    weight = np.ones(len(hand))
    if contact is not None:
        weight[: len(members)] += 2.0 * np.clip(contact[members], 0, 1)
    occ_c, occ_r = _occluders(j, m, side)
    # The hand hides itself too: finger chains and the palm slab (its mid-plane behind the markers).
    palm = m[lay["palm"]] + 0.012 * shapes.palm_normal(m, side)
    occ_t = np.concatenate([occ_r, np.full(len(hand) + len(palm), 0.004)])  # in front by more than this
    occ_c = np.concatenate([occ_c, hand, palm])
    occ_r = np.concatenate([occ_r, np.full(len(hand), 0.009), np.full(len(palm), 0.014)])
    verts, faces = _np(object_vertices), _faces(object_faces)
    if verts is not None and faces is not None:
        obj = _surface_points(verts, faces)
    else:
        obj = verts if verts is not None else _np(object_points)
    near = None
    if obj is not None:
        o = _subsample(obj, 8000)
        near = o[np.linalg.norm(o - centre, axis=1) < reach]
        # The whole object hides the hand (and a camera must not look through it): about 800
        # of its points as spheres as wide as their spacing.
        sub = o[:: max(1, len(o) // 800)]
        ext = np.maximum(sub.max(0) - sub.min(0), 1e-3)
        spacing = float(np.sqrt(2 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2]) / len(sub)))
        r_obj = float(np.clip(0.6 * spacing, 0.004, 0.03))
        occ_c = np.concatenate([occ_c, sub])
        occ_r = np.concatenate([occ_r, np.full(len(sub), r_obj)])
        occ_t = np.concatenate([occ_t, np.full(len(sub), r_obj)])
    support = _support("hand_camera", support_vertices, support_faces)
    if support is not None:
        sp = _surface_points(*support, n=6000)
        tri = support[0][support[1]]
        area = 0.5 * float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum())
        r_sup = float(np.clip(0.6 * np.sqrt(area / len(sp)), 0.004, 0.03))
        sp = sp[np.linalg.norm(sp - centre, axis=1) < 0.4]
        occ_c = np.concatenate([occ_c, sp])
        occ_r = np.concatenate([occ_r, np.full(len(sp), r_sup)])
        occ_t = np.concatenate([occ_t, np.full(len(sp), r_sup)])
    rel = occ_c[None] - hand[:, None]  # (H, O, 3)
    best, best_score = None, -np.inf
    for d in _view_candidates():
        along = rel @ d  # towards the camera
        across = np.linalg.norm(rel - along[..., None] * d, axis=-1)
        hidden = ((along > occ_t[None]) & (across < occ_r[None] + 0.004)).any(1)
        score = float(np.sum(weight * ~hidden) / np.sum(weight)) + 0.12 * d[2]
        if score > best_score:
            best, best_score = d, score
    frame = [hand] if near is None or not len(near) else [hand, near]
    w, h = size
    return fit_camera(np.concatenate(frame), best, fov=fov, aspect=w / h, margin=1.25, min_distance=0.2)


# ---------------------------------------------------------------------------------------------
# one frame


def _pixel_size(camera: Camera, height: int, at: np.ndarray) -> float:
    dist = float(np.linalg.norm(np.asarray(at) - np.asarray(camera.eye)))
    return dist / camera.focal(height)


class _Stage:
    """What stays put over the frames of a motion (camera, object, support, floor), rendered once.

    ``support`` is ``(vertices (V, 3), faces (F, 3))`` or ``None``; it is drawn solid and casts a
    drop shadow on the floor, as the object does.
    """

    def __init__(self, camera: Camera, size, verts, faces, points, bounds: np.ndarray, floor: bool = True,
                 supersample: int = _SUPERSAMPLE, support: tuple[np.ndarray, np.ndarray] | None = None):  # fmt: skip
        self.camera, self.size, self.ss = camera, (int(size[0]), int(size[1])), supersample
        w, h = self.size[0] * supersample, self.size[1] * supersample
        self.buffer = FrameBuffer(camera, w, h)
        self.object_triangles = np.zeros((0, 3, 3))
        part = None
        if verts is not None and faces is not None:
            part = shapes.object_part(verts, faces, _pixel_size(camera, h, verts.mean(0)))
        elif points is not None:
            part = shapes.points_part(points, camera)
        elif verts is not None:  # vertices without faces: a point cloud
            part = shapes.points_part(verts, camera)
        if part is not None:
            tris, colours = shapes.light(part, camera)
            self.buffer.add(tris, colours, part.group, cull=False)
            self.object_triangles = tris
        static = self.object_triangles
        if support is not None:
            sv, sf = support
            tris, colours = shapes.light(shapes.support_part(sv, sf, _pixel_size(camera, h, sv.mean(0))), camera)
            self.buffer.add(tris, colours, shapes.SUPPORT, cull=False)
            static = np.concatenate([static, tris])
        lo, hi = bounds[0, :2], bounds[1, :2]
        centre = 0.5 * (lo + hi)
        radius = 0.5 * float(np.linalg.norm(hi - lo)) + 0.7
        self.backdrop = Backdrop(camera, w, h, centre, radius, np.stack([lo - 0.3, hi + 0.3]), floor=floor,
                                 line_scale=supersample)  # fmt: skip
        if len(static):
            self.backdrop.add_static_shadow(static)

    def render(self, body: list[shapes.Part], label: str | None = None) -> np.ndarray:
        buf = self.buffer.copy()
        shadow_tris = [np.zeros((0, 3, 3))]
        for part in shapes.merge(body):
            tris, colours = shapes.light(part, self.camera)
            buf.add(tris, colours, part.group, cull=part.closed)
            shadow_tris.append(tris)
        image = finish(buf, self.backdrop, np.concatenate(shadow_tris), supersample=self.ss)
        if label:
            image = _label(image, label)
        return image


def _body(joints, markers, contact, body_mesh=None) -> list[shapes.Part]:
    if body_mesh is not None:
        return shapes.body_mesh_parts(body_mesh[0], body_mesh[1], markers, contact)
    if joints is not None:
        return shapes.body_parts(joints, markers, contact)
    if markers is not None:
        return shapes.marker_parts(markers, contact)
    return []


def _bounds(*arrays) -> np.ndarray:
    pts = np.concatenate([_subsample(a, 6000) for a in arrays if a is not None])
    return np.stack([pts.min(0), pts.max(0)])


def _stage_bounds(support, *arrays) -> np.ndarray:
    """:func:`_bounds` of the content and the part of the support near it (floor and shadows)."""
    box = _bounds(*arrays)
    near = _near_support(support, box)
    return box if near is None else _bounds(box, near)


def render_frame(joints=None, markers=None, object_vertices=None, object_faces=None, object_points=None,
                 marker_contact=None, camera: Camera | None = None, size=(480, 480), frame_label: str | None = None,
                 floor: bool = True, body_vertices=None, body_faces=None, support_vertices=None,
                 support_faces=None) -> np.ndarray:  # fmt: skip
    """Render one scene; returns an ``(H, W, 3)`` uint8 image.

    Args:
        joints: ``(22, 3)``: the capsule body (hands from ``markers`` when given).
        markers: ``(143, 3)``: hands (finger chains, palm); drawn as spheres when there are no joints.
        object_vertices, object_faces: ``(V, 3)``, ``(F, 3)`` the object mesh; or
        object_points: ``(P, 3)`` an object point cloud (splats).
        marker_contact: ``(143,)`` contact probabilities: hand markers coloured grey → red.
        camera: a :class:`Camera`; :func:`scene_camera` of the content when omitted.
        size: ``(W, H)`` pixels.
        frame_label: text drawn in the top-left corner (e.g. ``"frame 12/61"``).
        body_vertices, body_faces: ``(V, 3)``, ``(F, 3)`` a fitted body surface (SMPL-X or the
            procedural skin, :mod:`graspgen.fitting`) drawn instead of the capsule body.
        support_vertices, support_faces: ``(V, 3)``, ``(F, 3)`` the support the object stands
            on (a table, a shelf), drawn solid in a greyish wood colour.

    Raises:
        ValueError: when there is nothing to draw (a support alone is not enough), or a support
            with only one of its two arrays.
    """
    j, m = _np(joints), _np(markers)
    verts, faces, pts = _np(object_vertices), _faces(object_faces), _np(object_points)
    contact = _np(marker_contact)
    mesh = None if body_vertices is None or body_faces is None else (_np(body_vertices), _faces(body_faces))
    _check_any("render_frame", j, m, verts, pts, None if mesh is None else mesh[0])
    support = _support("render_frame", support_vertices, support_faces)
    if camera is None:
        camera = scene_camera(j, m if m is not None or mesh is None else mesh[0], verts, pts, size=size,
                              support_vertices=support_vertices, support_faces=support_faces)  # fmt: skip
    bounds = _stage_bounds(support, j, m, verts, pts, None if mesh is None else mesh[0])
    stage = _Stage(camera, size, verts, faces, pts, bounds, floor=floor, support=support)
    return stage.render(_body(j, m, contact, mesh), frame_label)


# ---------------------------------------------------------------------------------------------
# text and files


@cache
def _font(size: int):
    from PIL import ImageFont

    for name in ("DejaVuSans.ttf", "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf"):
        try:
            return ImageFont.truetype(name, size)
        except OSError:
            pass
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def _label(image: np.ndarray, text: str, size: int | None = None) -> np.ndarray:
    """``text`` on a translucent box in the top-left corner."""
    from PIL import Image, ImageDraw

    size = size or max(11, image.shape[0] // 30)
    img = Image.fromarray(image).convert("RGBA")
    overlay = Image.new("RGBA", img.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(overlay)
    font = _font(size)
    x0, y0, x1, y1 = draw.textbbox((6, 4), text, font=font)
    draw.rectangle((x0 - 4, y0 - 3, x1 + 4, y1 + 3), fill=(255, 255, 255, 170))
    draw.text((6, 4), text, font=font, fill=(20, 20, 20, 255))
    return np.asarray(Image.alpha_composite(img, overlay).convert("RGB"))


def _titled(image: np.ndarray, title: str | None, height: int = 26) -> np.ndarray:
    """``image`` with a white title bar above it (unchanged without a title)."""
    if not title:
        return image
    from PIL import Image, ImageDraw

    w = image.shape[1]
    out = Image.new("RGB", (w, image.shape[0] + height), (255, 255, 255))
    out.paste(Image.fromarray(image), (0, height))
    draw = ImageDraw.Draw(out)
    font = _font(int(height * 0.6))
    text = title
    while draw.textlength(text, font=font) > w - 8 and len(text) > 4:
        text = text[:-2]
    if text != title:
        text = text[:-1] + "…"
    tw = draw.textlength(text, font=font)
    draw.text(((w - tw) / 2, height * 0.18), text, font=font, fill=(20, 20, 20))
    return np.asarray(out)


def _sheet(panels: list[np.ndarray], columns: int, title: str | None = None, gap: int = 6) -> np.ndarray:
    """Panels (same size) in a grid on white, with an optional title above."""
    from PIL import Image

    h = max(p.shape[0] for p in panels)
    w = max(p.shape[1] for p in panels)
    columns = max(1, min(columns, len(panels)))
    rows = (len(panels) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * w + (columns + 1) * gap, rows * h + (rows + 1) * gap), (255, 255, 255))
    for i, p in enumerate(panels):
        r, c = divmod(i, columns)
        sheet.paste(Image.fromarray(p), (gap + c * (w + gap), gap + r * (h + gap)))
    return _titled(np.asarray(sheet), title, height=32)


def _save_png(path, image: np.ndarray) -> Path:
    from PIL import Image

    path = Path(path)
    fmt = "PNG" if path.suffix.lower() in (".png", "") else None
    with atomic_path(path) as tmp:
        Image.fromarray(image).save(tmp, format=fmt)
    return path


# ---------------------------------------------------------------------------------------------
# files


def _pixels(size: float) -> int:
    """Old matplotlib sizes were inches (4 → 480 px at 120 dpi); larger numbers are pixels."""
    px = int(round(size * 120)) if size <= 32 else int(round(size))
    return max(64, px + (px % 2))


def render_pose(path, joints=None, markers=None, object_vertices=None, object_faces=None, object_points=None,
                title: str | None = None, elev: float | None = None, azim: float | None = None,
                marker_contact=None, size=(600, 600), support_vertices=None, support_faces=None) -> Path:  # fmt: skip
    """Write a PNG of one pose (arrays as in :func:`render_frame`, the support included).

    ``elev``/``azim`` (degrees; ``azim`` from +x as in matplotlib) fix the view; by default the
    camera stands on the body's right, towards the front of the approach (:func:`scene_camera`).
    """
    j, m = _np(joints), _np(markers)
    verts, pts = _np(object_vertices), _np(object_points)
    _check_any("render_pose", j, m, verts, pts)
    sup = {"support_vertices": support_vertices, "support_faces": support_faces}
    camera = scene_camera(j, m, verts, pts, size=size, elevation=elev, world_azimuth=azim, **sup)
    image = render_frame(j, m, verts, object_faces, pts, marker_contact, camera=camera, size=size, **sup)
    return _save_png(path, _titled(image, title))


def render_grid(path, scenes: Sequence[dict], columns: int = 3, elev: float | None = None, azim: float | None = None,
                size=(360, 360)) -> Path:  # fmt: skip
    """Write a PNG with one panel per scene; each scene is a dict of :func:`render_frame` keyword
    arguments (``joints``, ``markers``, ``object_vertices``, ``object_faces``, ``object_points``,
    ``marker_contact``, ``support_vertices``, ``support_faces``) plus an optional ``title``."""
    if not scenes:
        raise ValueError("render_grid needs at least one scene")
    panels = []
    for scene in scenes:
        scene = dict(scene)
        title = scene.pop("title", None)
        j, m = _np(scene.get("joints")), _np(scene.get("markers"))
        verts, pts = _np(scene.get("object_vertices")), _np(scene.get("object_points"))
        _check_any("render_grid", j, m, verts, pts)
        sup = {"support_vertices": scene.get("support_vertices"), "support_faces": scene.get("support_faces")}
        camera = scene_camera(j, m, verts, pts, size=size, elevation=elev, world_azimuth=azim, **sup)
        image = render_frame(
            j, m, verts, scene.get("object_faces"), pts, scene.get("marker_contact"), camera=camera, size=size, **sup
        )
        panels.append(_titled(image, title or " "))
    return _save_png(path, _sheet(panels, columns))


def render_grasps(path, grasp_markers, grasp_joints=None, marker_contact=None, object_vertices=None,
                  object_faces=None, object_points=None, titles: list[str] | None = None, columns: int = 4,
                  size=(320, 360), title: str | None = None, support_vertices=None,
                  support_faces=None, hand: str = "right") -> Path:  # fmt: skip
    """Write a contact sheet of grasp samples: per sample a full-body view and a close-up of the
    grasping hand on the object, side by side.

    Args:
        grasp_markers: ``(K, 143, 3)``.
        grasp_joints: ``(K, 22, 3)`` (the capsule body) or ``None`` (markers as spheres).
        marker_contact: ``(K, 143)`` contact probabilities or ``None``.
        object_vertices, object_faces / object_points: the object (world), shared by all samples.
        titles: ``K`` panel titles (default ``"sample k"``).
        columns: samples per row; size: ``(W, H)`` of each of the two views.
        support_vertices, support_faces: ``(V, 3)``, ``(F, 3)`` the support under the object.
        hand: the grasping hand, ``"right"`` or ``"left"`` (a motion's ``metadata["hand"]``).
    """
    markers = _np(grasp_markers)
    if markers is None or markers.ndim != 3 or len(markers) == 0:
        raise ValueError("render_grasps needs grasp_markers of shape (K, 143, 3) with K ≥ 1")
    if hand not in ("right", "left"):
        raise ValueError(f"render_grasps: hand must be 'right' or 'left', got {hand!r}")
    joints, contact = _np(grasp_joints), _np(marker_contact)
    verts, faces, pts = _np(object_vertices), _faces(object_faces), _np(object_points)
    support = _support("render_grasps", support_vertices, support_faces)
    sup = {} if support is None else {"support_vertices": support[0], "support_faces": support[1]}
    panels = []
    for k in range(len(markers)):
        j = None if joints is None else joints[k]
        c = None if contact is None else contact[k]
        full = render_frame(j, markers[k], verts, faces, pts, c, size=size, **sup)
        close_cam = hand_camera(markers[k], j, verts, pts, size=size, side=hand[0].upper(), marker_contact=c,
                                object_faces=faces, **sup)  # fmt: skip
        close = render_frame(j, markers[k], verts, faces, pts, c, camera=close_cam, size=size, floor=False, **sup)
        close = _label(close, f"{hand} hand")
        pair = np.concatenate([full, np.full((size[1], 3, 3), 255, np.uint8), close], axis=1)
        name = titles[k] if titles is not None and k < len(titles) else f"sample {k}"
        panels.append(_titled(pair, name))
    return _save_png(path, _sheet(panels, columns, title=title))


def _contact_for(contact: np.ndarray | None, frame: int, num_frames: int, contact_frames: int) -> np.ndarray | None:
    """Per-frame contact: ``(T, 143)`` as given, ``(143,)`` on the last ``contact_frames`` frames
    (at most a quarter of the motion, at least its last frame)."""
    if contact is None:
        return None
    if contact.ndim == 2:
        return contact[frame]
    n = min(contact_frames, max(1, num_frames // 4))
    return contact if frame >= num_frames - n else None


def _motion(joints, markers, object_vertices, object_faces, object_points, marker_contact):
    j, m = _np(joints), _np(markers)
    verts, faces, pts = _np(object_vertices), _faces(object_faces), _np(object_points)
    contact = _np(marker_contact)
    if j is None and m is None:
        raise ValueError("a motion needs at least one of joints, markers")
    t = len(j) if j is not None else len(m)
    if j is not None and m is not None and len(m) != t:
        raise ValueError(f"joints have {t} frames but markers {len(m)}")
    return j, m, verts, faces, pts, contact, t


def render_motion_strip(path, joints, markers=None, object_vertices=None, object_faces=None, object_points=None,
                        num_panels: int = 6, title: str | None = None, marker_contact=None, size=(360, 400),
                        contact_frames: int = 10, body_vertices=None, body_faces=None, support_vertices=None,
                        support_faces=None) -> Path:  # fmt: skip
    """Write a PNG strip of ``num_panels`` frames evenly spaced over a motion, all seen by one
    camera (the whole motion and the object framed).

    Args:
        joints: ``(T, 22, 3)``; markers: ``(T, 143, 3)`` or ``None``.
        object_vertices / object_faces / object_points: a static object (world).
        marker_contact: ``(143,)`` contact probabilities shown on the last ``contact_frames``
            frames, or ``(T, 143)`` per frame.
        body_vertices, body_faces: ``(T, V, 3)``, ``(F, 3)`` a fitted body surface per frame,
            drawn instead of the capsule body.
        support_vertices, support_faces: ``(V, 3)``, ``(F, 3)`` the support (a table, a shelf)
            under the object.
    """
    j, m, verts, faces, pts, contact, t = _motion(
        joints, markers, object_vertices, object_faces, object_points, marker_contact
    )
    bv, bf = _np(body_vertices), _faces(body_faces)
    support = _support("render_motion_strip", support_vertices, support_faces)
    frames = np.linspace(0, t - 1, num_panels).round().astype(int)
    camera = scene_camera(j, m, verts, pts, size=size, support_vertices=support_vertices, support_faces=support_faces)
    stage = _Stage(camera, size, verts, faces, pts, _stage_bounds(support, j, m, verts, pts), support=support)
    panels = []
    for f in frames:
        mesh = None if bv is None or bf is None else (bv[f], bf)
        body = _body(
            None if j is None else j[f], None if m is None else m[f], _contact_for(contact, f, t, contact_frames), mesh
        )
        panels.append(stage.render(body, f"frame {f + 1}/{t}"))
    return _save_png(path, _sheet(panels, num_panels, title=title, gap=3))


def render_motion_video(path, joints, markers=None, object_vertices=None, object_faces=None, object_points=None,
                        fps: float = 30.0, size: float = 4, progress: bool = True, marker_contact=None,
                        contact_frames: int = 10, body_vertices=None, body_faces=None, support_vertices=None,
                        support_faces=None) -> Path:  # fmt: skip
    """Write an MP4 (libx264) or GIF (by suffix) of a motion, one rendered frame per motion frame,
    with a fixed camera and a frame counter.

    Args:
        joints: ``(T, 22, 3)``; markers ``(T, 143, 3)`` or ``None``.
        size: the frame's side: inches at 120 dpi (4 → 480 px) or, above 32, pixels.
        marker_contact, body_vertices, body_faces, support_vertices, support_faces: as in
            :func:`render_motion_strip`.
    """
    import imageio.v2 as imageio
    from tqdm.auto import tqdm

    j, m, verts, faces, pts, contact, t = _motion(
        joints, markers, object_vertices, object_faces, object_points, marker_contact
    )
    bv, bf = _np(body_vertices), _faces(body_faces)
    support = _support("render_motion_video", support_vertices, support_faces)
    px = _pixels(size)
    sup = {"support_vertices": support_vertices, "support_faces": support_faces}
    camera = scene_camera(j, m, verts, pts, size=(px, px), **sup)
    stage = _Stage(camera, (px, px), verts, faces, pts, _stage_bounds(support, j, m, verts, pts), support=support)
    path = Path(path)
    kwargs: dict = {"fps": fps}
    if path.suffix.lower() == ".mp4":
        kwargs.update(codec="libx264", macro_block_size=1, quality=7, pixelformat="yuv420p")
    elif path.suffix.lower() == ".gif":
        kwargs = {"duration": 1.0 / fps, "loop": 0}
    with atomic_path(path) as tmp, imageio.get_writer(str(tmp), **kwargs) as writer:
        for f in tqdm(range(t), desc=f"render {path.name}", disable=not progress, leave=False):
            mesh = None if bv is None or bf is None else (bv[f], bf)
            body = _body(
                None if j is None else j[f],
                None if m is None else m[f],
                _contact_for(contact, f, t, contact_frames),
                mesh,
            )
            writer.append_data(stage.render(body, f"frame {f + 1}/{t}"))
    return path
