"""The built-in procedural body: a rigid-bone skeleton with the SMPL-X joint layout and the
``f15_p22`` marker layout, for demos and tests when no SMPL-X model is available.

It is a stand-in, not a human body model: bones are rigid, the skin is a set of capsules, and
each marker is a bone-local offset placed where its (Vicon/SAGA) name says.

Conventions (docs/conventions.md): world z-up, metres. In the rest pose the body stands on the floor
(soles at z = 0) facing +y with its right side at +x, arms straight out sideways (T-pose), palms
down, thumbs forward. Every bone's rest frame is aligned with the world axes (x = body right,
y = forward, z = up), so a joint's local rotation is expressed in those axes.

Joints: the 22 SMPL-X body joints (:data:`graspgen.body.joints.JOINT_NAMES`) followed by 15
finger joints per hand (left then right; index, middle, pinky, ring, thumb; 3 each — the SMPL-X
order), 52 in all. Local joint angles are Euler angles ``(α, β, γ)`` with
``R = Rz(γ) · Ry(β) · Rx(α)``, bounded by :attr:`ProceduralBody.angle_limits`.

Shape parameters ``betas (B, 4)``: overall height, leg length, arm length, girth — each a
standard-normal-ish coefficient (±1 ≈ ±5 % height, ±4 % limb length, ±6 % width).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor

from graspgen.body.joints import JOINT_NAMES, JOINT_PARENTS, NUM_JOINTS
from graspgen.body.markers import MarkerSet, load_marker_set
from graspgen.body.model import BodyModel, BodyOutput
from graspgen.geometry.rotations import axis_angle_to_matrix, euler_to_matrix

__all__ = [
    "ProceduralBody",
    "ProceduralOutput",
    "ALL_JOINT_NAMES",
    "ALL_JOINT_PARENTS",
    "NUM_ALL_JOINTS",
    "NUM_SHAPE_PARAMS",
    "FINGER_NAMES",
]

FINGER_NAMES: tuple[str, ...] = ("index", "middle", "pinky", "ring", "thumb")
_HAND_JOINTS = tuple(f"{f}{k}" for f in FINGER_NAMES for k in (1, 2, 3))
ALL_JOINT_NAMES: tuple[str, ...] = (
    JOINT_NAMES + tuple(f"left_{j}" for j in _HAND_JOINTS) + tuple(f"right_{j}" for j in _HAND_JOINTS)
)
NUM_ALL_JOINTS = len(ALL_JOINT_NAMES)  # 52
NUM_SHAPE_PARAMS = 4


def _hand_parents(wrist: int, first: int) -> tuple[int, ...]:
    out = []
    for f in range(5):
        base = first + 3 * f
        out += [wrist, base, base + 1]
    return tuple(out)


ALL_JOINT_PARENTS: tuple[int, ...] = JOINT_PARENTS + _hand_parents(20, 22) + _hand_parents(21, 37)
_J = {n: i for i, n in enumerate(ALL_JOINT_NAMES)}

# ---------------------------------------------------------------------------------------------
# rest skeleton (right side; the left side mirrors x). Offsets are from the parent joint, metres.

_ANKLE_HEIGHT = 0.08
_THIGH, _SHIN = 0.39, 0.39
_UPPER_ARM, _FOREARM = 0.26, 0.25

_BODY_OFFSETS_RIGHT = {
    "pelvis": (0.0, 0.0, 0.0),  # placed by the root translation
    "right_hip": (0.075, -0.005, -0.09),
    "spine1": (0.0, -0.01, 0.11),
    "right_knee": (0.0, 0.0, -_THIGH),
    "spine2": (0.0, 0.01, 0.13),
    "right_ankle": (0.0, 0.0, -_SHIN),
    "spine3": (0.0, 0.0, 0.06),
    "right_foot": (0.0, 0.12, -0.05),
    "neck": (0.0, -0.02, 0.22),
    "right_collar": (0.08, -0.005, 0.14),
    "head": (0.0, 0.04, 0.09),
    "right_shoulder": (0.11, -0.01, 0.03),
    "right_elbow": (_UPPER_ARM, 0.0, 0.0),
    "right_wrist": (_FOREARM, 0.0, 0.0),
}
# Finger bases on the wrist (right hand, palm down, thumb towards +y) and phalanx lengths.
_FINGER_BASE = {
    "index": (0.085, 0.025, 0.0),
    "middle": (0.09, 0.004, 0.0),
    "ring": (0.085, -0.016, 0.0),
    "pinky": (0.075, -0.034, 0.0),
    "thumb": (0.025, 0.022, -0.012),
}
_PHALANGES = {  # proximal, middle, distal (joint 3 → tip)
    "index": (0.040, 0.025, 0.021),
    "middle": (0.045, 0.028, 0.022),
    "ring": (0.042, 0.026, 0.021),
    "pinky": (0.032, 0.020, 0.018),
    "thumb": (0.036, 0.030, 0.025),
}
_FINGER_RADIUS = {"index": 0.0085, "middle": 0.009, "ring": 0.0085, "pinky": 0.0075, "thumb": 0.0105}
_THUMB_DIR = np.array([1.0, 0.8, -0.25]) / np.linalg.norm([1.0, 0.8, -0.25])
# The thumb's pad faces the fingers and the palm side: the part of (0.3, −0.6, −1) orthogonal to the thumb.
_t = np.array([0.3, -0.6, -1.0])
_THUMB_PAD = _t - _t.dot(_THUMB_DIR) * _THUMB_DIR
_THUMB_PAD /= np.linalg.norm(_THUMB_PAD)
_PALM_HALF_THICKNESS = 0.015


def _finger_dir(finger: str) -> np.ndarray:
    return _THUMB_DIR if finger == "thumb" else np.array([1.0, 0.0, 0.0])


def _finger_pad(finger: str) -> np.ndarray:
    return _THUMB_PAD if finger == "thumb" else np.array([0.0, 0.0, -1.0])


def _mirror(v) -> tuple[float, float, float]:
    return (-float(v[0]), float(v[1]), float(v[2]))


def _rest_offsets() -> np.ndarray:
    """``(52, 3)`` parent → joint offsets of the rest pose."""
    off = np.zeros((NUM_ALL_JOINTS, 3))
    for name, v in _BODY_OFFSETS_RIGHT.items():
        off[_J[name]] = v
        if name.startswith("right_"):
            off[_J["left_" + name[6:]]] = _mirror(v)
    for finger in FINGER_NAMES:
        d = _finger_dir(finger)
        p1, p2, _ = _PHALANGES[finger]
        right = [np.array(_FINGER_BASE[finger]), p1 * d, p2 * d]
        for k in range(3):
            off[_J[f"right_{finger}{k + 1}"]] = right[k]
            off[_J[f"left_{finger}{k + 1}"]] = _mirror(right[k])
    return off


# ---------------------------------------------------------------------------------------------
# markers: name → (bone, bone-local offset in the rest frame), right side; "L" markers mirror x.


def _body_marker_table() -> dict[str, tuple[str, tuple[float, float, float]]]:
    t: dict[str, tuple[str, tuple[float, float, float]]] = {
        "C7": ("spine3", (0.0, -0.08, 0.20)),
        "CLAV": ("spine3", (0.0, 0.07, 0.16)),
        "STRN": ("spine3", (0.0, 0.11, 0.03)),
        "T10": ("spine2", (0.0, -0.11, 0.02)),
        "MFWT": ("pelvis", (0.0, 0.11, 0.03)),
        "MBWT": ("pelvis", (0.0, -0.11, 0.06)),
        "ARIEL": ("head", (0.0, 0.0, 0.21)),
    }
    sided = {
        "FWT": ("pelvis", (0.11, 0.085, 0.03)),
        "BWT": ("pelvis", (0.07, -0.10, 0.05)),
        "THI": ("hip", (0.07, 0.01, -0.20)),
        "KNE": ("knee", (0.05, 0.0, 0.0)),  # lateral knee
        "KNI": ("knee", (-0.05, 0.0, 0.0)),  # medial knee
        "SHN": ("knee", (0.015, 0.05, -0.18)),
        "ANK": ("ankle", (0.045, 0.0, 0.0)),  # lateral malleolus
        "HEL": ("ankle", (0.0, -0.065, -0.05)),  # back of the heel, below the ankle
        "FSH": ("collar", (0.10, 0.06, 0.03)),
        "BSH": ("collar", (0.10, -0.07, 0.03)),
        "UPA": ("shoulder", (0.13, -0.045, 0.0)),
        # Epicondyles lie on the elbow's flexion axis (z in the palm-down T-pose), on the humerus.
        "ELB": ("shoulder", (_UPPER_ARM, 0.0, 0.035)),
        "IEL": ("shoulder", (_UPPER_ARM, 0.0, -0.035)),
        "FRM": ("elbow", (0.12, -0.035, 0.0)),
        "OWR": ("elbow", (_FOREARM, -0.028, 0.0)),  # ulnar (little-finger) side of the wrist
        "IWR": ("elbow", (_FOREARM, 0.028, 0.0)),  # radial (thumb) side of the wrist
        "MT1": ("foot", (-0.03, -0.01, 0.0)),  # first metatarsal head, medial
        "MT5": ("foot", (0.04, -0.03, 0.0)),  # fifth metatarsal head, lateral
        "TOE": ("foot", (-0.01, 0.06, 0.02)),
        "FHD": ("head", (0.045, 0.08, 0.12)),
        "BHD": ("head", (0.045, -0.085, 0.10)),
        "EYE1": ("head", (0.032, 0.09, 0.092)),  # upper eyelid
        "EYE2": ("head", (0.032, 0.09, 0.078)),  # lower eyelid
        "IHAND": ("wrist", (0.07, 0.03, 0.012)),  # back of the hand, thumb side
        "OHAND": ("wrist", (0.06, -0.04, 0.01)),  # back of the hand, little-finger side
    }
    central = {"pelvis", "spine1", "spine2", "spine3", "neck", "head"}
    for key, (bone, off) in sided.items():
        for side, prefix in (("right", "R"), ("left", "L")):
            b = bone if bone in central else f"{side}_{bone}"
            o = off if side == "right" else _mirror(off)
            t[prefix + key] = (b, tuple(o))
    # Mouth ring and chin (face group).
    for k in range(8):
        a = 2 * math.pi * k / 8
        t[f"MTH{k + 1}"] = ("head", (0.022 * math.cos(a), 0.095, 0.02 + 0.012 * math.sin(a)))
    t["CHN1"] = ("head", (0.01, 0.085, -0.028))
    t["CHN2"] = ("head", (-0.01, 0.085, -0.028))
    # Fingers: k = 1, 2 on the pads of the proximal and middle phalanges, 3 on the fingertip pad
    # beyond the last joint. Thumb: THM1 on the metacarpal, THM2–3 on the phalanges, THM4 the tip.
    short = {"index": "IDX", "middle": "MID", "ring": "RNG", "pinky": "PNK"}
    for finger, code in short.items():
        r = _FINGER_RADIUS[finger]
        lengths = _PHALANGES[finger]
        for k in range(3):
            frac = 0.65 if k == 2 else 0.5
            off = np.array([lengths[k] * frac, 0.0, -r])
            t["R" + code + str(k + 1)] = (f"right_{finger}{k + 1}", tuple(off))
            t["L" + code + str(k + 1)] = (f"left_{finger}{k + 1}", _mirror(off))
    r = _FINGER_RADIUS["thumb"]
    lengths = _PHALANGES["thumb"]
    thumb = [
        ("THM1", 1, 0.5 * lengths[0]),
        ("THM2", 2, 0.5 * lengths[1]),
        ("THM3", 3, 0.45 * lengths[2]),
        ("THM4", 3, 0.85 * lengths[2]),
    ]
    for name, bone_k, along in thumb:
        off = along * _THUMB_DIR + r * _THUMB_PAD
        t["R" + name] = (f"right_thumb{bone_k}", tuple(off))
        t["L" + name] = (f"left_thumb{bone_k}", _mirror(off))
    return t


def _palm_offsets() -> list[tuple[float, float, float]]:
    """22 points on the right palm face (wrist-local): a 5×4 grid plus two on the thenar eminence."""
    z = -_PALM_HALF_THICKNESS
    pts = [(x, y, z) for x in (0.015, 0.032, 0.049, 0.066, 0.080) for y in (-0.030, -0.012, 0.006, 0.024)]
    # The thumb's base covers the grid point (0.032, 0.024): move it beside the thumb.
    pts[pts.index((0.032, 0.024, z))] = (0.040, 0.018, z)
    pts += [(0.028, 0.036, z + 0.002), (0.012, 0.030, z + 0.002)]
    return pts


def _marker_layout(marker_set: MarkerSet) -> tuple[np.ndarray, np.ndarray]:
    """``bones (N,)`` and ``offsets (N, 3)`` of the markers, in the marker set's order."""
    table = _body_marker_table()
    palm = _palm_offsets()
    left_palm = [int(i) for i in marker_set.groups["left_palm"]]
    right_palm = [int(i) for i in marker_set.groups["right_palm"]]
    bones, offsets = [], []
    for i, name in enumerate(marker_set.names):
        if i in right_palm:
            bone, off = "right_wrist", palm[right_palm.index(i)]
        elif i in left_palm:
            bone, off = "left_wrist", _mirror(palm[left_palm.index(i)])
        elif name in table:
            bone, off = table[name]
        else:
            raise KeyError(f"procedural body: no placement for marker {name!r} of marker set {marker_set.name!r}")
        bones.append(_J[bone])
        offsets.append(off)
    return np.array(bones), np.array(offsets, dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# joint limits (radians), right side / central; the left side mirrors (β, γ → −β, −γ).

_LIMITS_RIGHT: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float]]] = {
    "pelvis": ((-math.pi, math.pi),) * 3,
    "spine1": ((-0.6, 0.3), (-0.35, 0.35), (-0.5, 0.5)),
    "spine2": ((-0.6, 0.3), (-0.35, 0.35), (-0.5, 0.5)),
    "spine3": ((-0.6, 0.3), (-0.35, 0.35), (-0.5, 0.5)),
    "neck": ((-0.6, 0.5), (-0.4, 0.4), (-0.7, 0.7)),
    "head": ((-0.5, 0.5), (-0.3, 0.3), (-0.6, 0.6)),
    "right_hip": ((-0.6, 2.2), (-0.8, 0.4), (-0.7, 0.7)),
    "right_knee": ((-2.4, 0.0), (-0.05, 0.05), (-0.1, 0.1)),
    "right_ankle": ((-0.8, 0.7), (-0.4, 0.4), (-0.5, 0.5)),
    "right_foot": ((-0.3, 0.8), (-0.1, 0.1), (-0.1, 0.1)),
    "right_collar": ((-0.3, 0.3), (-0.3, 0.3), (-0.4, 0.4)),
    "right_shoulder": ((-1.6, 1.6), (-1.6, 1.6), (-1.0, 1.9)),
    "right_elbow": ((-1.6, 1.6), (-0.1, 0.1), (0.0, 2.6)),
    "right_wrist": ((-0.5, 0.5), (-1.2, 1.2), (-0.5, 0.6)),
    "right_thumb1": ((-1.3, 0.4), (-0.4, 0.9), (-0.9, 0.5)),
    "right_thumb2": ((-1.0, 0.3), (-0.3, 1.0), (-0.4, 0.4)),
    "right_thumb3": ((-1.0, 0.3), (-0.3, 1.0), (-0.4, 0.4)),
}
for _f in ("index", "middle", "ring", "pinky"):
    _LIMITS_RIGHT[f"right_{_f}1"] = ((-0.1, 0.1), (-0.3, 1.6), (-0.3, 0.3))
    _LIMITS_RIGHT[f"right_{_f}2"] = ((-0.05, 0.05), (0.0, 1.9), (-0.05, 0.05))
    _LIMITS_RIGHT[f"right_{_f}3"] = ((-0.05, 0.05), (0.0, 1.4), (-0.05, 0.05))


def _angle_limits() -> np.ndarray:
    """``(52, 3, 2)`` lower/upper Euler-angle limits."""
    lim = np.zeros((NUM_ALL_JOINTS, 3, 2))
    for name, v in _LIMITS_RIGHT.items():
        lim[_J[name]] = v
        if name.startswith("right_"):
            m = np.array(v)
            mirrored = m.copy()
            mirrored[1:] = -m[1:, ::-1]
            lim[_J["left_" + name[6:]]] = mirrored
    return lim


def _neutral_angles() -> np.ndarray:
    """``(52, 3)`` a relaxed standing pose: arms down by the sides, fingers slightly curled."""
    a = np.zeros((NUM_ALL_JOINTS, 3))
    a[_J["right_shoulder"]] = (0.0, 1.4, 0.1)
    a[_J["left_shoulder"]] = (0.0, -1.4, -0.1)
    a[_J["right_elbow"]] = (0.0, 0.0, 0.25)
    a[_J["left_elbow"]] = (0.0, 0.0, -0.25)
    for f in ("index", "middle", "ring", "pinky"):
        for k, v in ((1, 0.25), (2, 0.35), (3, 0.2)):
            a[_J[f"right_{f}{k}"], 1] = v
            a[_J[f"left_{f}{k}"], 1] = -v
    return a


# ---------------------------------------------------------------------------------------------
# capsule skin: (bone, start offset, end offset, radius); offsets are bone-local (rest frame).


def _capsules() -> list[tuple[int, tuple, tuple, float, int]]:
    caps: list[tuple[str, tuple, tuple, float]] = [
        ("pelvis", (-0.07, -0.01, -0.02), (0.07, -0.01, -0.02), 0.105),
        ("spine1", (0.0, 0.0, 0.0), (0.0, 0.01, 0.13), 0.105),
        ("spine2", (0.0, 0.0, 0.0), (0.0, 0.0, 0.08), 0.11),
        ("spine3", (-0.09, -0.01, 0.08), (0.09, -0.01, 0.08), 0.09),
        ("neck", (0.0, 0.0, 0.0), (0.0, 0.03, 0.08), 0.05),
        ("head", (0.0, 0.0, 0.05), (0.0, 0.01, 0.12), 0.09),
    ]
    sided = [
        ("hip", (0.0, 0.0, 0.0), (0.0, 0.0, -_THIGH), 0.065),
        ("knee", (0.0, 0.0, 0.0), (0.0, 0.0, -_SHIN), 0.048),
        ("ankle", (0.0, -0.035, -0.045), (0.0, 0.10, -0.045), 0.035),
        ("foot", (0.0, 0.0, -0.005), (0.0, 0.055, -0.005), 0.025),
        ("collar", (0.0, 0.0, 0.0), (0.11, -0.01, 0.03), 0.05),
        ("shoulder", (0.0, 0.0, 0.0), (_UPPER_ARM, 0.0, 0.0), 0.045),
        # The forearm stops short of the wrist so its end cap does not swallow the palm.
        ("elbow", (0.0, 0.0, 0.0), (_FOREARM - 0.03, 0.0, 0.0), 0.033),
    ]
    for y in (-0.03, -0.01, 0.01, 0.026):
        sided.append(("wrist", (0.012, y, 0.0), (0.078, y, 0.0), _PALM_HALF_THICKNESS))
    for finger in FINGER_NAMES:
        d = _finger_dir(finger)
        r = _FINGER_RADIUS[finger]
        for k in range(3):
            sided.append((f"{finger}{k + 1}", (0.0, 0.0, 0.0), tuple(_PHALANGES[finger][k] * d), r))
    # Capsules that run along a bone end at the child joint, so they follow limb-length shapes.
    child_of = {"hip": "knee", "knee": "ankle", "shoulder": "elbow"}
    for finger in FINGER_NAMES:
        child_of[f"{finger}1"] = f"{finger}2"
        child_of[f"{finger}2"] = f"{finger}3"
    out = [(_J[b], s, e, r, -1) for b, s, e, r in caps]
    for bone, s, e, r in sided:
        for side in ("right", "left"):
            child = _J[f"{side}_{child_of[bone]}"] if bone in child_of else -1
            ss, ee = (s, e) if side == "right" else (_mirror(s), _mirror(e))
            out.append((_J[f"{side}_{bone}"], ss, ee, r, child))
    return out


def _capsule_template(rings: int = 4, segments: int = 10) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A unit capsule along +x from 0 to 1: ``unit (V, 3)`` sphere directions, ``along (V,)``
    in {0, 1} (which end a vertex follows) and watertight ``faces (F, 3)``."""
    dirs, along = [], []
    # Hemisphere at the start (x ≤ 0), then at the end (x ≥ 0); latitude from −x pole to +x pole.
    lats = np.concatenate([np.linspace(-math.pi / 2, 0, rings + 1), np.linspace(0, math.pi / 2, rings + 1)])
    ends = np.concatenate([np.zeros(rings + 1), np.ones(rings + 1)])
    dirs.append((-1.0, 0.0, 0.0))
    along.append(0.0)
    ring_ids = []
    for lat, end in zip(lats[1:-1], ends[1:-1], strict=True):
        ids = []
        for s in range(segments):
            phi = 2 * math.pi * s / segments
            dirs.append((math.sin(lat), math.cos(lat) * math.cos(phi), math.cos(lat) * math.sin(phi)))
            along.append(end)
            ids.append(len(dirs) - 1)
        ring_ids.append(ids)
    dirs.append((1.0, 0.0, 0.0))
    along.append(1.0)
    faces = []
    first, last = ring_ids[0], ring_ids[-1]
    for s in range(segments):
        faces.append((0, first[(s + 1) % segments], first[s]))
    for a, b in zip(ring_ids[:-1], ring_ids[1:], strict=True):
        for s in range(segments):
            s1 = (s + 1) % segments
            faces.append((a[s], a[s1], b[s1]))
            faces.append((a[s], b[s1], b[s]))
    top = len(dirs) - 1
    for s in range(segments):
        faces.append((top, last[s], last[(s + 1) % segments]))
    return np.array(dirs), np.array(along), np.array(faces)


# ---------------------------------------------------------------------------------------------


@dataclass
class ProceduralOutput(BodyOutput):
    """:class:`BodyOutput` plus the full skeleton.

    Attributes:
        all_joints: ``(B, 52, 3)`` body and finger joints (:data:`ALL_JOINT_NAMES`).
        rotations: ``(B, 52, 3, 3)`` global bone rotations.
        faces: ``(F, 3)`` the skin mesh faces when ``vertices`` is set.
    """

    all_joints: Tensor | None = None
    rotations: Tensor | None = None
    faces: Tensor | None = None


class ProceduralBody(BodyModel):
    """Rigid-bone procedural body with the SMPL-X joint layout and the ``f15_p22`` markers.

    Args:
        marker_set: marker set name (``"f15_p22"``; ``"f0_p5"`` works too, its five ``palm5_*``
            markers per hand taking the first five palm points).

    Buffers: ``rest_offsets (52, 3)``, ``angle_limits (52, 3, 2)``, ``neutral (52, 3)``,
    ``marker_bones (N,)``, ``marker_offsets (N, 3)``, capsule data, ``faces (F, 3)``.
    """

    def __init__(self, marker_set: str = "f15_p22") -> None:
        super().__init__()
        self.marker_set = load_marker_set(marker_set)
        self.register_buffer("parents", torch.tensor(ALL_JOINT_PARENTS, dtype=torch.long), persistent=False)
        self.register_buffer("rest_offsets", torch.tensor(_rest_offsets(), dtype=torch.float32), persistent=False)
        self.register_buffer("angle_limits", torch.tensor(_angle_limits(), dtype=torch.float32), persistent=False)
        self.register_buffer("neutral", torch.tensor(_neutral_angles(), dtype=torch.float32), persistent=False)
        bones, offsets = _marker_layout(self.marker_set)
        self.register_buffer("marker_bones", torch.tensor(bones, dtype=torch.long), persistent=False)
        self.register_buffer("marker_offsets", torch.tensor(offsets, dtype=torch.float32), persistent=False)

        # Shape masks: which offsets scale with leg length, arm length and girth (x only).
        leg = np.zeros(NUM_ALL_JOINTS)
        arm = np.zeros(NUM_ALL_JOINTS)
        girth = np.zeros(NUM_ALL_JOINTS)
        for side in ("left", "right"):
            leg[[_J[f"{side}_knee"], _J[f"{side}_ankle"]]] = 1
            arm[[_J[f"{side}_elbow"], _J[f"{side}_wrist"]]] = 1
            girth[[_J[f"{side}_hip"], _J[f"{side}_collar"]]] = 1
        self.register_buffer("_leg_mask", torch.tensor(leg, dtype=torch.float32), persistent=False)
        self.register_buffer("_arm_mask", torch.tensor(arm, dtype=torch.float32), persistent=False)
        self.register_buffer("_girth_mask", torch.tensor(girth, dtype=torch.float32), persistent=False)
        torso = {_J[n] for n in ("pelvis", "spine1", "spine2", "spine3")}
        self.register_buffer("_marker_girth", torch.tensor([float(b in torso) for b in bones]), persistent=False)

        caps = _capsules()
        self.register_buffer("capsule_bones", torch.tensor([c[0] for c in caps], dtype=torch.long), persistent=False)
        self.register_buffer("capsule_start", torch.tensor([c[1] for c in caps], dtype=torch.float32), persistent=False)
        self.register_buffer("capsule_end", torch.tensor([c[2] for c in caps], dtype=torch.float32), persistent=False)
        self.register_buffer(
            "capsule_radius", torch.tensor([c[3] for c in caps], dtype=torch.float32), persistent=False
        )
        child = torch.tensor([c[4] for c in caps], dtype=torch.long)
        self.register_buffer("_capsule_child", child.clamp_min(0), persistent=False)
        self.register_buffer("_capsule_has_child", (child >= 0)[:, None], persistent=False)
        dirs, along, faces = _capsule_template()
        self.register_buffer("_tmpl_dirs", torch.tensor(dirs, dtype=torch.float32), persistent=False)
        self.register_buffer("_tmpl_along", torch.tensor(along, dtype=torch.float32), persistent=False)
        v = len(dirs)
        all_faces = np.concatenate([faces + i * v for i in range(len(caps))])
        self.register_buffer("faces", torch.tensor(all_faces, dtype=torch.long), persistent=False)
        # Skin vertices of each hand (palm and finger capsules), e.g. for contact measured on a surface.
        for side in ("right", "left"):
            bones = {_J[f"{side}_wrist"], *(_J[f"{side}_{f}{k}"] for f in FINGER_NAMES for k in (1, 2, 3))}
            ids = [c * v + i for c, cap in enumerate(caps) if cap[0] in bones for i in range(v)]
            self.register_buffer(f"_{side}_hand_vertices", torch.tensor(ids, dtype=torch.long), persistent=False)

        # Kinematic levels for batched FK: joints grouped by depth in the tree.
        depth = [0] * NUM_ALL_JOINTS
        for j in range(1, NUM_ALL_JOINTS):
            depth[j] = depth[ALL_JOINT_PARENTS[j]] + 1
        self._levels = [[j for j in range(NUM_ALL_JOINTS) if depth[j] == d] for d in range(max(depth) + 1)]
        order = [j for level in self._levels for j in level]
        self._order_pos = {j: i for i, j in enumerate(order)}
        self.register_buffer(
            "_inverse_order", torch.tensor([self._order_pos[j] for j in range(NUM_ALL_JOINTS)]), persistent=False
        )
        # Per level: its joints and their parents' positions in the level above (every parent is
        # one level up); buffers, so FK builds no index tensors per call and follows the device.
        for d, level in enumerate(self._levels[1:], start=1):
            self.register_buffer(f"_level{d}", torch.tensor(level), persistent=False)
            parents = [self._levels[d - 1].index(ALL_JOINT_PARENTS[j]) for j in level]
            self.register_buffer(f"_level{d}_parents", torch.tensor(parents), persistent=False)

    def hand_vertices(self, side: str = "right") -> Tensor:
        """``(H,)`` indices into :meth:`skin_vertices` of one hand's skin: the palm and finger
        capsules (the grasping hand's surface, where contact and penetration are measured)."""
        if side not in ("right", "left"):
            raise ValueError(f"side must be 'right' or 'left', got {side!r}")
        return getattr(self, f"_{side}_hand_vertices")

    # -- names and limits
    @staticmethod
    def joint_index(name: str) -> int:
        """Index of a joint in :data:`ALL_JOINT_NAMES` (e.g. ``"right_index3"``)."""
        try:
            return _J[name]
        except KeyError:
            raise KeyError(f"unknown joint {name!r}; known: {list(ALL_JOINT_NAMES)}") from None

    def clamp_angles(self, angles: Tensor) -> Tensor:
        """Clamp ``(..., 52, 3)`` Euler angles to :attr:`angle_limits`."""
        return torch.maximum(torch.minimum(angles, self.angle_limits[..., 1]), self.angle_limits[..., 0])

    def angles_from_unconstrained(self, u: Tensor) -> Tensor:
        """Map free parameters ``u (..., 52, 3)`` into the limits (sigmoid), for optimisation."""
        lo, hi = self.angle_limits[..., 0], self.angle_limits[..., 1]
        return lo + (hi - lo) * torch.sigmoid(u)

    def unconstrained_from_angles(self, angles: Tensor, margin: float = 1e-3) -> Tensor:
        """Inverse of :meth:`angles_from_unconstrained` (angles are clamped just inside the limits)."""
        lo, hi = self.angle_limits[..., 0], self.angle_limits[..., 1]
        frac = ((angles - lo) / (hi - lo).clamp_min(1e-6)).clamp(margin, 1 - margin)
        return torch.log(frac) - torch.log1p(-frac)

    def within_limits(self, angles: Tensor, tol: float = 1e-4) -> Tensor:
        """``(..., 52)`` bool: every angle of the joint is inside its limits (± ``tol``)."""
        lo, hi = self.angle_limits[..., 0], self.angle_limits[..., 1]
        return ((angles >= lo - tol) & (angles <= hi + tol)).all(-1)

    # -- skeleton
    def scaled_offsets(self, betas: Tensor | None, batch: int) -> tuple[Tensor, Tensor, Tensor]:
        """Offsets for shape ``betas (B, 4)``: ``joint offsets (B, 52, 3)``, ``marker offsets (B, N, 3)``
        and the per-body height scale ``(B,)``."""
        dev, dt = self.rest_offsets.device, self.rest_offsets.dtype
        if betas is None:
            betas = torch.zeros(batch, NUM_SHAPE_PARAMS, device=dev, dtype=dt)
        if betas.dim() == 1:
            betas = betas.expand(batch, -1)
        if betas.shape[-1] != NUM_SHAPE_PARAMS:
            raise ValueError(
                f"betas must be (B, {NUM_SHAPE_PARAMS}) (height, legs, arms, girth), got {tuple(betas.shape)}"
            )
        height = 1 + 0.05 * betas[:, 0]
        legs = 1 + 0.04 * betas[:, 1:2] * self._leg_mask
        arms = 1 + 0.04 * betas[:, 2:3] * self._arm_mask
        girth = 1 + 0.06 * betas[:, 3:4] * self._girth_mask
        off = self.rest_offsets * (height[:, None] * legs * arms)[..., None]
        off = torch.cat([off[..., :1] * girth[..., None], off[..., 1:]], dim=-1)
        mg = 1 + 0.06 * betas[:, 3:4] * self._marker_girth
        moff = self.marker_offsets * height[:, None, None]
        moff = torch.cat([moff[..., :2] * mg[..., None], moff[..., 2:]], dim=-1)
        return off, moff, height

    def rest_pelvis_height(self, betas: Tensor | None = None, batch: int = 1) -> Tensor:
        """``(B,)`` pelvis height at which the rest-pose soles touch z = 0."""
        off, _, height = self.scaled_offsets(betas, batch)
        return self._rest_pelvis_height(off, height)

    @staticmethod
    def _rest_pelvis_height(off: Tensor, height: Tensor) -> Tensor:
        hip, knee, ankle = _J["right_hip"], _J["right_knee"], _J["right_ankle"]
        return -(off[:, hip, 2] + off[:, knee, 2] + off[:, ankle, 2]) + _ANKLE_HEIGHT * height

    def forward_rotations(
        self,
        rotations: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        return_vertices: bool = False,
    ) -> ProceduralOutput:
        """Forward kinematics from local rotations.

        Args:
            rotations: ``(B, 52, 3, 3)`` local joint rotations (joint 0 = global orientation).
            transl: ``(B, 3)`` pelvis displacement from its rest position (rest: standing on the floor
                at the origin); zeros when omitted.
            betas: ``(B, 4)`` shape; zeros when omitted.
            return_vertices: also build the capsule skin mesh.

        Returns:
            :class:`ProceduralOutput` (joints ``(B, 22, 3)``, markers ``(B, N, 3)``, ...).
        """
        if rotations.dim() != 4 or rotations.shape[1:] != (NUM_ALL_JOINTS, 3, 3):
            raise ValueError(f"rotations must be (B, {NUM_ALL_JOINTS}, 3, 3), got {tuple(rotations.shape)}")
        b = rotations.shape[0]
        off, moff, height = self.scaled_offsets(betas, b)
        off = off.to(rotations.dtype)
        root = torch.zeros(b, 3, dtype=rotations.dtype, device=rotations.device)
        root = torch.cat([root[:, :2], self._rest_pelvis_height(off, height.to(off))[:, None]], dim=-1)
        if transl is not None:
            root = root + transl
        g_levels, p_levels = [rotations[:, :1]], [root[:, None]]
        for d in range(1, len(self._levels)):
            idx, par = getattr(self, f"_level{d}"), getattr(self, f"_level{d}_parents")
            g_par = g_levels[-1][:, par]
            g_levels.append(g_par @ rotations[:, idx])
            p_levels.append(p_levels[-1][:, par] + (g_par @ off[:, idx, :, None])[..., 0])
        g_all = torch.cat(g_levels, dim=1)[:, self._inverse_order]
        p_all = torch.cat(p_levels, dim=1)[:, self._inverse_order]
        mb = self.marker_bones
        markers = p_all[:, mb] + (g_all[:, mb] @ moff.to(rotations.dtype)[..., None])[..., 0]
        vertices = faces = None
        if return_vertices:
            vertices = self.skin_vertices(p_all, g_all, betas)
            faces = self.faces
        return ProceduralOutput(
            joints=p_all[:, :NUM_JOINTS],
            markers=markers,
            vertices=vertices,
            all_joints=p_all,
            rotations=g_all,
            faces=faces,
        )

    def forward_angles(
        self,
        angles: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        return_vertices: bool = False,
    ) -> ProceduralOutput:
        """Forward kinematics from Euler angles ``(B, 52, 3)`` (joint 0: global orientation)."""
        return self.forward_rotations(euler_to_matrix(angles), transl, betas, return_vertices)

    def forward(
        self,
        global_orient: Tensor,
        body_pose: Tensor,
        transl: Tensor | None = None,
        betas: Tensor | None = None,
        left_hand_pose: Tensor | None = None,
        right_hand_pose: Tensor | None = None,
        return_vertices: bool = False,
    ) -> ProceduralOutput:
        """SMPL-X-style call with axis-angle poses (interchangeable with :class:`SMPLXBody`).

        Args:
            global_orient: ``(B, 3)`` axis-angle of the root.
            body_pose: ``(B, 63)`` axis-angle of joints 1–21.
            transl: ``(B, 3)`` pelvis displacement from rest.
            betas: ``(B, 4)`` shape.
            left_hand_pose, right_hand_pose: ``(B, 45)`` axis-angle of the 15 finger joints; a flat
                hand when omitted.
        """
        b = global_orient.shape[0]
        if body_pose.shape[-1] != 63 and body_pose.shape[-2:] != (21, 3):
            raise ValueError(f"body_pose must be (B, 63), got {tuple(body_pose.shape)}")
        zeros = torch.zeros(b, 45, dtype=global_orient.dtype, device=global_orient.device)
        aa = torch.cat(
            [
                global_orient.reshape(b, 3),
                body_pose.reshape(b, 63),
                (zeros if left_hand_pose is None else left_hand_pose).reshape(b, 45),
                (zeros if right_hand_pose is None else right_hand_pose).reshape(b, 45),
            ],
            dim=-1,
        ).reshape(b, NUM_ALL_JOINTS, 3)
        return self.forward_rotations(axis_angle_to_matrix(aa), transl, betas, return_vertices)

    # -- skin
    def capsules(
        self, all_joints: Tensor, rotations: Tensor, betas: Tensor | None = None
    ) -> tuple[Tensor, Tensor, Tensor]:
        """World capsules of posed bodies.

        Args:
            all_joints: ``(B, 52, 3)``; rotations: ``(B, 52, 3, 3)`` (from :meth:`forward_rotations`).

        Returns:
            ``start (B, C, 3)``, ``end (B, C, 3)``, ``radius (B, C)``.
        """
        b = all_joints.shape[0]
        height = self.scaled_offsets(betas, b)[2].to(all_joints.dtype)
        cb = self.capsule_bones
        g = rotations[:, cb]
        s = all_joints[:, cb] + (g @ (self.capsule_start * height[:, None, None])[..., None])[..., 0]
        e = all_joints[:, cb] + (g @ (self.capsule_end * height[:, None, None])[..., None])[..., 0]
        e = torch.where(self._capsule_has_child, all_joints[:, self._capsule_child], e)
        return s, e, self.capsule_radius * height[:, None]

    def skin_vertices(self, all_joints: Tensor, rotations: Tensor, betas: Tensor | None = None) -> Tensor:
        """``(B, V, 3)`` the capsule skin mesh (faces: :attr:`faces`), each capsule watertight."""
        s, e, r = self.capsules(all_joints, rotations, betas)
        axis = e - s
        length = axis.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        x = axis / length
        # An orthonormal frame per capsule with x along its axis.
        helper = torch.where(
            (x[..., 2:].abs() < 0.9), torch.tensor([0.0, 0.0, 1.0]).to(x), torch.tensor([0.0, 1.0, 0.0]).to(x)
        )
        y = torch.nn.functional.normalize(torch.cross(helper, x, dim=-1), dim=-1)
        z = torch.cross(x, y, dim=-1)
        frame = torch.stack([x, y, z], dim=-1)  # (B, C, 3, 3) columns
        local = self._tmpl_dirs[None, None] * r[..., None, None]  # (B, C, V, 3)
        pts = local @ frame.transpose(-1, -2) + s[:, :, None] + self._tmpl_along[None, None, :, None] * axis[:, :, None]
        return pts.reshape(all_joints.shape[0], -1, 3)

    def neutral_angles(self, batch: int = 1) -> Tensor:
        """``(B, 52, 3)`` the relaxed standing pose (arms down)."""
        return self.neutral.expand(batch, -1, -1).clone()


def capsule_distance(points: Tensor, start: Tensor, end: Tensor, radius: Tensor) -> Tensor:
    """Signed distance from points to capsules (negative inside), the minimum over capsules.

    Args:
        points: ``(B, P, 3)``; start, end: ``(B, C, 3)``; radius: ``(B, C)``.

    Returns:
        ``(B, P)``.
    """
    axis = end - start  # (B, C, 3)
    rel = points[:, :, None] - start[:, None]  # (B, P, C, 3)
    t = ((rel * axis[:, None]).sum(-1) / (axis * axis).sum(-1).clamp_min(1e-12)[:, None]).clamp(0, 1)
    closest = start[:, None] + t[..., None] * axis[:, None]
    d = (points[:, :, None] - closest).norm(dim=-1) - radius[:, None]
    return d.min(dim=-1).values


__all__.append("capsule_distance")
