"""Triangle meshes for the renderer: capsules, a capsule body on the 22 joints, hands from the
markers, contact spheres, object meshes and point splats, and Lambert/Blinn vertex lighting.

All builders return :class:`Part` triangle soups in world coordinates (metres, z-up).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np

from graspgen.body.markers import BODY_PARTS, load_marker_set
from graspgen.geometry.paths import convex_hull_indices

__all__ = [
    "Part",
    "BODY_COLOUR",
    "HAND_COLOUR",
    "OBJECT_COLOUR",
    "contact_colour",
    "capsules",
    "body_parts",
    "marker_parts",
    "object_part",
    "support_part",
    "SUPPORT_COLOUR",
    "points_part",
    "hand_points",
    "body_forward",
]

BODY_COLOUR = np.array([0.42, 0.56, 0.86])
HAND_COLOUR = np.array([0.52, 0.66, 0.93])
# Right limbs a little lighter, left limbs a little darker, so that sides can be told apart.
_RIGHT_COLOUR = np.array([0.50, 0.64, 0.93])
_LEFT_COLOUR = np.array([0.33, 0.45, 0.74])
_RIGHT_HAND = np.array([0.60, 0.73, 0.98])
_LEFT_HAND = np.array([0.42, 0.54, 0.82])
_LEFT_JOINTS = {1, 4, 7, 10, 13, 16, 18, 20}
_RIGHT_JOINTS = {2, 5, 8, 11, 14, 17, 19, 21}
OBJECT_COLOUR = np.array([0.97, 0.60, 0.16])
# A muted, greyish wood: far from the orange object and the blue body, darker than the floor.
SUPPORT_COLOUR = np.array([0.64, 0.57, 0.50])
_HEAD_COLOUR = np.array([0.48, 0.60, 0.88])
_NOSE_COLOUR = np.array([0.30, 0.40, 0.70])
_NO_CONTACT = np.array([0.70, 0.70, 0.72])
_CONTACT = np.array([0.90, 0.06, 0.08])

# Groups (outlines treat every group from 2 to 4 as one body; the support, 0, is its own).
SUPPORT, OBJECT, BODY, HAND, CONTACT, OBJECT_POINTS = 0, 1, 2, 3, 4, 5

_PART_COLOURS = {
    "body": BODY_COLOUR,
    "foot": np.array([0.35, 0.62, 0.55]),
    "head": np.array([0.55, 0.48, 0.80]),
    "face": np.array([0.60, 0.50, 0.70]),
    "eyelids": np.array([0.60, 0.50, 0.70]),
    "left_fingers": HAND_COLOUR,
    "right_fingers": HAND_COLOUR,
    "left_palm": HAND_COLOUR,
    "right_palm": HAND_COLOUR,
}


def contact_colour(p: np.ndarray) -> np.ndarray:
    """Grey (p = 0) → red (p = 1), ``(..., 3)``."""
    p = np.clip(np.asarray(p, float), 0, 1)[..., None]
    return _NO_CONTACT + p * (_CONTACT - _NO_CONTACT)


@dataclass
class Part:
    """A triangle soup: ``vertices (V, 3)``, ``normals (V, 3)``, ``albedo (V, 3)``, ``faces (F, 3)``,
    its outline ``group`` and whether its winding is consistent (closed, outward: back faces
    may be culled) or it must be lit from both sides."""

    vertices: np.ndarray
    normals: np.ndarray
    albedo: np.ndarray
    faces: np.ndarray
    group: int
    closed: bool = True

    @property
    def num_triangles(self) -> int:
        return len(self.faces)


def merge(parts: list[Part]) -> list[Part]:
    """Concatenate parts of the same ``(group, closed)`` (fewer, larger rasteriser calls)."""
    by_key: dict[tuple[int, bool], list[Part]] = {}
    for p in parts:
        if p is not None and p.num_triangles:
            by_key.setdefault((p.group, p.closed), []).append(p)
    out = []
    for (group, closed), ps in by_key.items():
        offsets = np.cumsum([0] + [len(p.vertices) for p in ps[:-1]])
        out.append(Part(
            np.concatenate([p.vertices for p in ps]),
            np.concatenate([p.normals for p in ps]),
            np.concatenate([p.albedo for p in ps]),
            np.concatenate([p.faces + o for p, o in zip(ps, offsets)]),
            group,
            closed,
        ))  # fmt: skip
    return out


def light(part: Part, camera) -> tuple[np.ndarray, np.ndarray]:
    """World triangles ``(F, 3, 3)`` and lit vertex colours ``(F, 3, 3)``: a key light above and
    to the left of the camera, a weak fill from the right, sky/ground ambient and a little
    specular."""
    right, up, forward = camera.basis()
    key = _unit(-0.45 * right + 0.8 * up - 0.55 * forward)
    fill = _unit(0.7 * right + 0.1 * up - 0.5 * forward)
    n = part.normals
    eye = np.asarray(camera.eye, float)
    view = _unit(eye - part.vertices)
    if not part.closed:  # two-sided: face the camera
        n = np.where((np.sum(n * view, 1) < 0)[:, None], -n, n)
    ambient = 0.30 + 0.06 * n[:, 2]
    diffuse = 0.62 * np.maximum(n @ key, 0) + 0.22 * np.maximum(n @ fill, 0)
    half = _unit(key[None] + view)
    spec = 0.16 * np.maximum(np.sum(n * half, 1), 0) ** 24
    colour = part.albedo * (ambient + diffuse)[:, None] + spec[:, None]
    colour = np.clip(colour, 0, 1).astype(np.float32)
    return part.vertices[part.faces], colour[part.faces]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


@cache
def _capsule_template(segments: int, rings: int):
    """Ring layout of a capsule: per vertex the end (0 = a, 1 = b), latitude and longitude;
    faces wound counter-clockwise seen from outside."""
    phi_a = np.linspace(-np.pi / 2, 0, rings + 1)
    phi_b = np.linspace(0, np.pi / 2, rings + 1)
    end = np.r_[np.zeros(rings + 1), np.ones(rings + 1)]
    phi = np.r_[phi_a, phi_b]
    theta = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    nr = len(phi)
    ring_i, seg_j = np.meshgrid(np.arange(nr), np.arange(segments), indexing="ij")
    v_end, v_phi, v_theta = end[ring_i].ravel(), phi[ring_i].ravel(), theta[seg_j].ravel()
    i, j = np.meshgrid(np.arange(nr - 1), np.arange(segments), indexing="ij")
    i, j = i.ravel(), j.ravel()
    jn = (j + 1) % segments
    a, b, c, d = i * segments + j, (i + 1) * segments + j, (i + 1) * segments + jn, i * segments + jn
    # The first and last rings are poles: drop the triangles collapsed there.
    lower, upper = np.stack([a, d, c], 1)[i > 0], np.stack([a, c, b], 1)[i < nr - 2]
    faces = np.concatenate([lower, upper])
    return v_end, v_phi, v_theta, faces


def capsules(a, b, ra, rb, colour, group: int = BODY, u=None, ra_v=None, rb_v=None,
             segments: int = 16, rings: int = 4) -> Part | None:  # fmt: skip
    """Capsules from ``a`` to ``b`` (``(B, 3)``), tapered from radius ``ra`` to ``rb`` (``(B,)``), with
    hemispherical (or, with ``ra_v``/``rb_v``, elliptical: ``u`` is the wide axis) cross-sections.
    ``colour`` is ``(3,)`` or ``(B, 3)``. Spheres are capsules with ``a == b``."""
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    nb = len(a)
    if nb == 0:
        return None
    ra = np.broadcast_to(np.asarray(ra, float), (nb,))
    rb = np.broadcast_to(np.asarray(rb, float), (nb,))
    ra_v = ra if ra_v is None else np.broadcast_to(np.asarray(ra_v, float), (nb,))
    rb_v = rb if rb_v is None else np.broadcast_to(np.asarray(rb_v, float), (nb,))
    axis = b - a
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(length > 1e-9, axis / np.maximum(length, 1e-12), np.array([0.0, 0.0, 1.0]))
    if u is None:
        helper = np.where(np.abs(axis[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
        u = np.cross(axis, helper)
    else:
        u = np.atleast_2d(np.asarray(u, float))
        u = u - np.sum(u * axis, 1, keepdims=True) * axis
        bad = np.linalg.norm(u, axis=1) < 1e-6
        if bad.any():
            helper = np.where(np.abs(axis[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
            u[bad] = np.cross(axis, helper)[bad]
    u = _unit(u)
    v = np.cross(axis, u)
    v_end, v_phi, v_theta, faces = _capsule_template(segments, rings)
    e = v_end[None, :, None]
    centre = a[:, None] * (1 - e) + b[:, None] * e
    r_u = np.where(v_end[None] > 0.5, rb[:, None], ra[:, None])
    r_v = np.where(v_end[None] > 0.5, rb_v[:, None], ra_v[:, None])
    r_ax = np.minimum(r_u, r_v)
    sp, cp = np.sin(v_phi)[None], np.cos(v_phi)[None]
    ct, st = np.cos(v_theta)[None], np.sin(v_theta)[None]
    offset = (
        (r_ax * sp)[..., None] * axis[:, None]
        + (r_u * cp * ct)[..., None] * u[:, None]
        + (r_v * cp * st)[..., None] * v[:, None]
    )
    normal = (
        (sp / r_ax)[..., None] * axis[:, None]
        + (cp * ct / r_u)[..., None] * u[:, None]
        + (cp * st / r_v)[..., None] * v[:, None]
    )
    nv = len(v_end)
    verts = (centre + offset).reshape(-1, 3)
    normals = _unit(normal).reshape(-1, 3)
    colour = np.broadcast_to(np.asarray(colour, float).reshape(-1, 3), (nb, 3))
    albedo = np.repeat(colour, nv, axis=0)
    all_faces = (faces[None] + (np.arange(nb) * nv)[:, None, None]).reshape(-1, 3)
    return Part(verts, normals, albedo, all_faces, group, True)


def spheres(centres, radius, colour, group: int = BODY, segments: int = 10, rings: int = 3) -> Part | None:
    centres = np.atleast_2d(np.asarray(centres, float))
    return capsules(centres, centres, radius, radius, colour, group, segments=segments, rings=rings)


# ---------------------------------------------------------------------------------------------
# the body

# (child joint) → (radius at the parent end, radius at the child end), metres.
_LIMBS = {
    1: (0.085, 0.080), 2: (0.085, 0.080),  # pelvis → hips
    4: (0.075, 0.055), 5: (0.075, 0.055),  # thighs
    7: (0.052, 0.040), 8: (0.052, 0.040),  # shins
    10: (0.042, 0.034), 11: (0.042, 0.034),  # feet (ankle → ball)
    13: (0.060, 0.055), 14: (0.060, 0.055),  # spine3 → collars
    15: (0.050, 0.050),  # neck
    16: (0.055, 0.050), 17: (0.055, 0.050),  # collars → shoulders
    18: (0.047, 0.038), 19: (0.047, 0.038),  # upper arms
    20: (0.036, 0.029), 21: (0.036, 0.029),  # forearms
}  # fmt: skip
# Torso: (parent, child) → (wide, deep radius at the parent, at the child).
_TORSO = {
    (0, 3): (0.150, 0.110, 0.140, 0.100),
    (3, 6): (0.140, 0.100, 0.145, 0.100),
    (6, 9): (0.145, 0.100, 0.160, 0.105),
    (9, 12): (0.160, 0.105, 0.110, 0.075),
}
_HEAD_RADIUS = 0.10


@cache
def _hand_layout(side: str) -> dict:
    """Marker indices of one hand (``"R"``/``"L"``) in ``f15_p22``: finger chains (base → tip),
    palm markers, back-of-hand markers and the two wrist markers."""
    ms = load_marker_set("f15_p22")
    chains = [[ms.index(f"{side}{c}{k}") for k in (1, 2, 3)] for c in ("IDX", "MID", "RNG", "PNK")]
    chains.append([ms.index(f"{side}THM{k}") for k in (1, 2, 3, 4)])
    palm = [int(i) for i in ms.groups["right_palm" if side == "R" else "left_palm"]]
    back = [ms.index(f"{side}IHAND"), ms.index(f"{side}OHAND")]
    wrist = [ms.index(f"{side}OWR"), ms.index(f"{side}IWR")]
    fingers = [int(i) for i in ms.groups["right_fingers" if side == "R" else "left_fingers"]]
    members = sorted(set(fingers) | set(palm) | set(back) | {chains[4][0]})
    return {"chains": chains, "palm": palm, "back": back, "wrist": wrist, "members": members}


def hand_points(markers: np.ndarray, joints: np.ndarray | None = None, side: str = "R") -> np.ndarray:
    """The markers of one hand plus its wrist (``(M, 3)``), e.g. to frame a close-up."""
    lay = _hand_layout(side)
    wrist = joints[21 if side == "R" else 20][None] if joints is not None else markers[lay["wrist"]]
    return np.concatenate([markers[lay["members"]], markers[lay["wrist"]], wrist])


def palm_normal(markers: np.ndarray, side: str = "R") -> np.ndarray:
    """Unit normal of the palm's plane, pointing to the back of the hand."""
    lay = _hand_layout(side)
    palm, back = markers[lay["palm"]], markers[lay["back"]]
    normal = np.linalg.svd(palm - palm.mean(0), full_matrices=False)[2][-1]
    return -normal if np.dot(back.mean(0) - palm.mean(0), normal) < 0 else normal


def _palm_slab(points: np.ndarray, normal: np.ndarray, thickness: float, colour) -> list[Part]:
    """A rounded slab over the convex outline of ``points`` (on its palm-side face): front and
    back faces plus capsules along the rim."""
    centre = points.mean(0)
    e1 = _unit(np.cross(normal, [0.0, 0.0, 1.0]) if abs(normal[2]) < 0.9 else np.cross(normal, [1.0, 0.0, 0.0]))
    e2 = np.cross(normal, e1)
    rel = points - centre
    hull = convex_hull_indices(np.stack([rel @ e1, rel @ e2], 1))
    r = 0.5 * thickness
    rim = points[hull] + r * normal  # mid-plane
    mid = rim.mean(0)
    n = len(rim)
    parts = []
    for sign in (-1.0, 1.0):
        face_v = np.concatenate([[mid], rim]) + sign * r * normal
        k = np.arange(n)
        faces = np.stack([np.zeros(n, int), 1 + k, 1 + (k + 1) % n], 1)
        normals = np.broadcast_to(sign * normal, face_v.shape).copy()
        parts.append(
            Part(face_v, normals, np.broadcast_to(np.asarray(colour, float), face_v.shape).copy(), faces, HAND, False)
        )
    parts.append(capsules(rim, np.roll(rim, -1, 0), r, r, colour, HAND, segments=10, rings=2))
    return parts


def _hand(markers: np.ndarray, wrist: np.ndarray, side: str, contact: np.ndarray | None,
          colour=HAND_COLOUR) -> list[Part]:  # fmt: skip
    """Finger chains (wrist → markers, base to tip) as thin capsules, the palm as a rounded
    slab over the palm markers and finger bases, and, with ``contact``, every hand marker as a
    small sphere coloured by its probability."""
    lay = _hand_layout(side)
    parts = []
    a, b, ra, rb = [], [], [], []
    for k, chain in enumerate(lay["chains"]):
        pts = np.concatenate([wrist[None], markers[chain]])
        thumb = k == 4
        r_base = 0.012 if thumb else 0.010
        r_tip = 0.0095 if thumb else (0.0080 if k == 3 else 0.0088)
        radii = np.linspace(r_base, r_tip, len(pts))
        a.append(pts[:-1])
        b.append(pts[1:])
        ra.append(radii[:-1])
        rb.append(radii[1:])
    parts.append(capsules(np.concatenate(a), np.concatenate(b), np.concatenate(ra), np.concatenate(rb),
                          colour, HAND, segments=10, rings=2))  # fmt: skip
    normal = palm_normal(markers, side)
    outline = np.concatenate([markers[lay["palm"]], wrist[None] - 0.01 * normal])
    parts += _palm_slab(outline, normal, 0.024, colour)
    if contact is not None:
        # Finger markers sit on the chains' axes: their spheres are a little thicker than the fingers.
        idx = [i for chain in lay["chains"] for i in chain]
        parts.append(
            spheres(
                markers[idx],
                0.0115 + 0.0025 * contact[idx],
                contact_colour(contact[idx]),
                CONTACT,
                segments=10,
                rings=3,
            )
        )
        idx = lay["palm"] + lay["back"]
        parts.append(
            spheres(
                markers[idx], 0.005 + 0.004 * contact[idx], contact_colour(contact[idx]), CONTACT, segments=8, rings=2
            )
        )
    return parts


def body_forward(joints: np.ndarray) -> np.ndarray:
    """Horizontal unit facing direction from the hips (a body facing +y has its right hip at +x)."""
    right = joints[2] - joints[1]
    f = np.cross([0.0, 0.0, 1.0], right)
    f[2] = 0
    n = np.linalg.norm(f)
    return f / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])


def body_parts(joints: np.ndarray, markers: np.ndarray | None = None, contact: np.ndarray | None = None) -> list[Part]:
    """The capsule body on ``joints (22, 3)``; hands from ``markers (143, 3)`` when given (else
    stubs); hand markers coloured by ``contact (143,)`` probabilities when given."""
    j = np.asarray(joints, float)
    parts = []
    children = np.array(sorted(_LIMBS))
    parents = np.array([_parent(c) for c in children])
    a, b = j[parents].copy(), j[children].copy()
    ra = np.array([_LIMBS[c][0] for c in children])
    rb = np.array([_LIMBS[c][1] for c in children])
    if markers is not None and len(markers) == 143:
        # Feet from heel to toe markers (the ankle → foot-joint bone floats above the sole).
        ms = load_marker_set("f15_p22")
        for child, heel, toe in ((10, "LHEL", "LTOE"), (11, "RHEL", "RTOE")):
            k = int(np.nonzero(children == child)[0][0])
            a[k] = markers[ms.index(heel)] + np.array([0.0, 0.0, 0.01])
            b[k] = markers[ms.index(toe)]
            ra[k], rb[k] = 0.038, 0.030
    colours = np.array([_LEFT_COLOUR if c in _LEFT_JOINTS else _RIGHT_COLOUR if c in _RIGHT_JOINTS else BODY_COLOUR
                        for c in children])  # fmt: skip
    parts.append(capsules(a, b, ra, rb, colours, BODY))
    # Torso: elliptical capsules, wide across the body.
    lr_low = j[1] - j[2]
    lr_high = j[16] - j[17]
    keys = list(_TORSO)
    ta = np.array([j[p] for p, _ in keys])
    tb = np.array([j[c] for _, c in keys])
    u = np.array([lr_low, 0.5 * (lr_low + lr_high), lr_high, lr_high])
    r = np.array([_TORSO[k] for k in keys])
    parts.append(capsules(ta, tb, r[:, 0], r[:, 2], BODY_COLOUR, BODY, u=u, ra_v=r[:, 1], rb_v=r[:, 3], segments=20))
    # Head with a nose (so that the facing direction shows).
    up = _unit(j[15] - j[12])
    centre = j[15] + 0.05 * up
    fwd = body_forward(j)
    head_fwd = _unit(fwd - np.dot(fwd, up) * up)
    parts.append(spheres(centre, _HEAD_RADIUS, _HEAD_COLOUR, BODY, segments=18, rings=6))
    parts.append(spheres(centre + 0.092 * head_fwd - 0.01 * up, 0.022, _NOSE_COLOUR, BODY, segments=10, rings=3))
    if markers is not None and len(markers) == 143:
        m = np.asarray(markers, float)
        parts += _hand(m, j[21], "R", contact, _RIGHT_HAND)
        parts += _hand(m, j[20], "L", contact, _LEFT_HAND)
        if contact is not None:
            parts.append(_body_contacts(m, contact))
    else:
        for wrist, elbow in ((21, 19), (20, 18)):
            d = _unit(j[wrist] - j[elbow])
            colour = _RIGHT_HAND if wrist == 21 else _LEFT_HAND
            parts.append(capsules(j[wrist], j[wrist] + 0.08 * d, 0.03, 0.025, colour, HAND, segments=10, rings=2))
    return [p for p in parts if p is not None]


def _parent(child: int) -> int:
    from graspgen.body.joints import JOINT_PARENTS

    return JOINT_PARENTS[child]


def _body_contacts(markers: np.ndarray, contact: np.ndarray) -> Part | None:
    """Non-hand markers with a contact probability ≥ 0.3 (e.g. a forearm on the table)."""
    hands = set(_hand_layout("R")["members"]) | set(_hand_layout("L")["members"])
    idx = [i for i in range(len(markers)) if i not in hands and contact[i] >= 0.3]
    if not idx:
        return None
    return spheres(markers[idx], 0.018, contact_colour(contact[idx]), CONTACT, segments=8, rings=2)


def marker_parts(markers: np.ndarray, contact: np.ndarray | None = None) -> list[Part]:
    """Markers without joints: spheres coloured by body part; hands as finger chains and palm
    (wrist estimated from the wrist markers)."""
    m = np.asarray(markers, float)
    if len(m) != 143:
        return [spheres(m, 0.018, BODY_COLOUR, BODY, segments=8, rings=2)]
    ms = load_marker_set("f15_p22")
    hands = set(_hand_layout("R")["members"]) | set(_hand_layout("L")["members"])
    rest = [i for i in range(len(m)) if i not in hands]
    part_ids = ms.part_ids.numpy()
    colours = np.array([_PART_COLOURS[BODY_PARTS[part_ids[i]]] for i in rest])
    if contact is not None:
        hot = np.array([contact[i] >= 0.3 for i in rest])
        colours[hot] = contact_colour(contact[np.array(rest)[hot]])
    parts = [spheres(m[rest], 0.02, colours, BODY, segments=10, rings=3)]
    for side in ("R", "L"):
        wrist = m[_hand_layout(side)["wrist"]].mean(0)
        parts += _hand(m, wrist, side, contact, _RIGHT_HAND if side == "R" else _LEFT_HAND)
    return [p for p in parts if p is not None]


# ---------------------------------------------------------------------------------------------
# objects


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    n = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    return _unit(n)


def simplify(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering on a ``cell``-sized grid (for meshes far finer than the pixels)."""
    keys = np.floor(vertices / cell).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    counts = np.bincount(inverse)
    new_v = np.stack([np.bincount(inverse, vertices[:, k]) for k in range(3)], 1) / counts[:, None]
    f = inverse[faces]
    ok = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    f = f[ok]
    if len(f):
        f = np.unique(f, axis=0)
    return new_v, f


def body_mesh_parts(
    vertices: np.ndarray, faces: np.ndarray, markers: np.ndarray | None = None, contact: np.ndarray | None = None
) -> list[Part]:
    """A fitted body surface (SMPL-X or the procedural skin), smooth-shaded in the body colour;
    with ``contact (143,)`` the hand markers of ``markers (143, 3)`` in contact (p ≥ 0.3) as
    small coloured spheres on it."""
    part = object_part(vertices, faces)
    part.albedo[:] = BODY_COLOUR
    part.group = BODY
    parts = [part]
    if markers is not None and contact is not None and len(markers) == 143:
        hot = np.nonzero(np.asarray(contact) >= 0.3)[0]
        if len(hot):
            parts.append(
                spheres(
                    np.asarray(markers, float)[hot],
                    0.006,
                    contact_colour(np.asarray(contact)[hot]),
                    CONTACT,
                    segments=8,
                    rings=2,
                )
            )
    return [p for p in parts if p is not None]


def support_part(vertices: np.ndarray, faces: np.ndarray, pixel_size: float | None = None) -> Part:
    """The support's mesh (``(V, 3)``, ``(F, 3)``: a table, a shelf) as :func:`object_part` draws
    an object, in :data:`SUPPORT_COLOUR` and its own outline group."""
    return object_part(vertices, faces, pixel_size, colour=SUPPORT_COLOUR, group=SUPPORT)


def object_part(vertices: np.ndarray, faces: np.ndarray, pixel_size: float | None = None,
                colour: np.ndarray = OBJECT_COLOUR, group: int = OBJECT) -> Part:  # fmt: skip
    """The object mesh (``(V, 3)``, ``(F, 3)``), two-sided, in ``colour``; simplified when its
    triangles are much smaller than ``pixel_size`` (metres per pixel at the object)."""
    v = np.asarray(vertices, float)
    f = np.asarray(faces, np.int64)
    if pixel_size is not None and len(f) > 4000:
        edge = np.median(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1))
        if edge < 0.6 * pixel_size:
            v2, f2 = simplify(v, f, 1.2 * pixel_size)
            if len(f2) >= 200:
                v, f = v2, f2
    # Smooth normals except across creases sharper than 40° (a box keeps flat faces).
    vn = vertex_normals(v, f)
    tri = v[f]
    fn = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    corner = vn[f]
    smooth = np.sum(corner * fn[:, None], -1) > np.cos(np.radians(40))
    corner = np.where(smooth[..., None], corner, fn[:, None])
    soup = tri.reshape(-1, 3)
    faces = np.arange(len(soup)).reshape(-1, 3)
    albedo = np.broadcast_to(np.asarray(colour, float), soup.shape).copy()
    return Part(soup, corner.reshape(-1, 3), albedo, faces, group, False)


def points_part(points: np.ndarray, camera, radius: float | None = None) -> Part:
    """Object points as camera-facing hexagonal splats with sphere-like shading."""
    p = np.asarray(points, float).reshape(-1, 3)
    if radius is None:
        ext = np.maximum(p.max(0) - p.min(0), 1e-3)
        area = 2 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2])
        radius = float(np.clip(0.75 * np.sqrt(area / max(len(p), 1)), 0.002, 0.02))
    right, up, forward = camera.basis()
    ang = np.linspace(0, 2 * np.pi, 6, endpoint=False)
    rim = np.cos(ang)[:, None] * right + np.sin(ang)[:, None] * up  # (6, 3)
    verts = np.concatenate([p[:, None], p[:, None] + radius * rim[None]], 1).reshape(-1, 3)
    normals = np.concatenate(
        [
            np.broadcast_to(-forward, (len(p), 1, 3)),
            np.broadcast_to(_unit(0.8 * rim - 0.6 * forward), (len(p), 6, 3)),
        ],
        1,
    ).reshape(-1, 3)
    k = np.arange(6)
    fan = np.stack([np.zeros(6, int), 1 + (k + 1) % 6, 1 + k], 1)  # counter-clockwise seen by the camera
    faces = (fan[None] + 7 * np.arange(len(p))[:, None, None]).reshape(-1, 3)
    return Part(verts, normals, np.broadcast_to(OBJECT_COLOUR, verts.shape).copy(), faces, OBJECT_POINTS, False)
