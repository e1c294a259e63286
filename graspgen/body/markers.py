"""Marker sets on the SMPL-X surface (SAGA's marker set, MIT licence: see ``data/SAGA-LICENSE.txt``).

``f15_p22`` (N = 143) is the grasping set used by every stage; ``f0_p5`` (N = 79) is SAGA's
motion set (no fingers, five palm markers per hand), kept for comparisons. Both are built from
``data/smplx_markerset.json`` by walking its groups in file order and taking each group's
vertex ids in file order (docs/conventions.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import torch
from torch import Tensor

from graspgen.geometry.frames import FloorTransform, body_frame

__all__ = [
    "MarkerSet",
    "load_marker_set",
    "marker_body_frame",
    "waist_marker_indices",
    "MARKER_SETS",
    "BODY_PARTS",
    "WAIST_MARKERS",
]

# The waist ring (front/back, left/right/middle): the pelvis of a marker-only body.
WAIST_MARKERS = {"left": ("LFWT", "LBWT"), "right": ("RFWT", "RBWT"), "middle": ("MFWT", "MBWT")}

# Which JSON groups each marker set takes, in file order.
MARKER_SETS: dict[str, tuple[str, ...]] = {
    "f15_p22": ("body", "foot", "head", "finger", "hand", "face", "eyelids", "palm"),
    "f0_p5": ("body", "foot", "head", "hand", "face", "eyelids", "palm_5"),
}

# The 9 body parts of the part embedding; hands are split by side because the grasping hand
# is the one that matters.
BODY_PARTS: tuple[str, ...] = (
    "body",
    "foot",
    "head",
    "face",
    "eyelids",
    "left_fingers",
    "right_fingers",
    "left_palm",
    "right_palm",
)


@dataclass(frozen=True)
class MarkerSet:
    """A named list of SMPL-X vertices used as markers.

    Attributes:
        name: ``"f15_p22"`` or ``"f0_p5"``.
        names: ``N`` marker names (palm markers are ``palm_<k>``, ``palm5_<k>``).
        vertex_ids: ``(N,)`` SMPL-X vertex index of each marker.
        groups: group name → ``(n,)`` sorted marker indices. Holds the JSON groups
            (``body``, ``foot``, ``head``, ``finger``, ``hand``, ``face``, ``eyelids``, ``palm`` or
            ``palm_5``) and the derived sets ``left_hand``, ``right_hand``, ``left_fingers``,
            ``right_fingers``, ``fingers``, ``left_palm``, ``right_palm``, ``palm``, ``feet``,
            ``heels``, ``toes``.
        part_ids: ``(N,)`` index into :data:`BODY_PARTS` for each marker.
        distance_from_skin: ``(N,)`` SAGA's nominal marker offset from the skin, metres.
    """

    name: str
    names: list[str]
    vertex_ids: Tensor
    groups: dict[str, Tensor] = field(repr=False)
    part_ids: Tensor = field(repr=False)
    distance_from_skin: Tensor = field(repr=False)

    def __len__(self) -> int:
        return len(self.names)

    def index(self, marker_name: str) -> int:
        """Position of a marker by name, e.g. ``index("RHEL") == 25`` in ``f15_p22``.

        >>> load_marker_set("f15_p22").index("RHEL")
        25
        """
        try:
            return self.names.index(marker_name)
        except ValueError:
            raise KeyError(f"marker {marker_name!r} is not in marker set {self.name!r}") from None

    # Named subsets used across the library.
    @property
    def right_hand(self) -> Tensor:
        return self.groups["right_hand"]

    @property
    def left_hand(self) -> Tensor:
        return self.groups["left_hand"]

    @property
    def fingers(self) -> Tensor:
        return self.groups["fingers"]

    @property
    def palm(self) -> Tensor:
        return self.groups["palm"]

    @property
    def feet(self) -> Tensor:
        return self.groups["feet"]

    @property
    def heels(self) -> Tensor:
        return self.groups["heels"]

    @property
    def toes(self) -> Tensor:
        return self.groups["toes"]


@cache
def _waist_indices(marker_set: str) -> dict[str, tuple[int, ...]]:
    ms = load_marker_set(marker_set)
    return {k: tuple(ms.index(n) for n in names) for k, names in WAIST_MARKERS.items()}


def marker_body_frame(
    markers: Tensor,
    marker_set: MarkerSet | str = "f15_p22",
    differentiable: bool = False,
    visible: Tensor | None = None,
) -> FloorTransform:
    """The body-canonical frame of marker-only bodies: the centre of the six waist markers at
    x = y = 0 (z kept), facing +y (the left → right waist direction turned onto +x).

    The marker-set counterpart of :func:`graspgen.geometry.canonicalize_motion` (pelvis and hip
    joints): masked-marker pretraining and the grasp VAE's refiner both see markers in this
    frame, so a pretrained refiner is used in the frame it was trained in.

    Args:
        markers: ``(B, N, 3)``.
        marker_set: the set the markers follow (its name or a :class:`MarkerSet`).
        differentiable: keep the gradient to ``markers`` (a model that predicts the markers
            learns where its body frame is); by default the frame is a data normalisation.
        visible: ``(B, N)`` bool, the markers the frame may read (e.g. not the ones a
            masked-marker task hides, so that a hidden marker moves no visible input); each of
            the three waist pairs (left, middle, right) needs a visible marker. All markers by
            default.

    Returns:
        The :class:`~graspgen.geometry.FloorTransform` world → body frame.

    A waist ring around (2, 3) at 1 m height, its front (``*FWT``) at +x and its left at +y: the
    body faces +x, so the frame turns it by +pi/2 and moves it above the origin (z kept):

    >>> import torch
    >>> ms = load_marker_set("f15_p22")
    >>> waist = {"LFWT": [2.1, 3.15, 1.0], "LBWT": [1.9, 3.15, 1.0], "MFWT": [2.1, 3.0, 1.0],
    ...          "MBWT": [1.9, 3.0, 1.0], "RFWT": [2.1, 2.85, 1.0], "RBWT": [1.9, 2.85, 1.0]}
    >>> markers = torch.zeros(1, len(ms), 3)
    >>> markers[0, [ms.index(name) for name in waist]] = torch.tensor(list(waist.values()))
    >>> frame = marker_body_frame(markers, ms)
    >>> frame.yaw, frame.translation
    (tensor([1.5708]), tensor([[2., 3., 0.]]))
    """
    ms = load_marker_set(marker_set) if isinstance(marker_set, str) else marker_set
    if markers.dim() != 3 or markers.shape[1:] != (len(ms), 3):
        raise ValueError(f"markers must be (B, {len(ms)}, 3) for marker set {ms.name!r}, got {tuple(markers.shape)}")
    groups = _waist_indices(ms.name)
    if visible is not None:
        if visible.shape != markers.shape[:2]:
            raise ValueError(f"visible must be (B, N) = {tuple(markers.shape[:2])}, got {tuple(visible.shape)}")
        for name, index in groups.items():
            if not visible[:, list(index)].any(dim=1).all():
                raise ValueError(f"visible hides both {name} waist markers of a frame")
    with torch.set_grad_enabled(differentiable and torch.is_grad_enabled()):
        side = {}
        for k, index in groups.items():
            pts = markers[:, list(index)]
            if visible is None:
                side[k] = pts.mean(dim=1)
            else:
                w = visible[:, list(index), None].to(pts.dtype)
                side[k] = (pts * w).sum(dim=1) / w.sum(dim=1)
        origin = (side["left"] + side["right"] + side["middle"]) / 3  # the six markers' mean
        return body_frame(origin, side["left"], side["right"])


def waist_marker_indices(marker_set: MarkerSet | str = "f15_p22") -> tuple[int, ...]:
    """The indices of the six waist markers :func:`marker_body_frame` is read from (left, right,
    middle pairs), e.g. the markers a masked-marker task never hides."""
    ms = load_marker_set(marker_set) if isinstance(marker_set, str) else marker_set
    return tuple(i for index in _waist_indices(ms.name).values() for i in index)


def _indices(values) -> Tensor:
    return torch.tensor(sorted(values), dtype=torch.long)


@cache
def _raw_groups() -> tuple[tuple[str, float, tuple[tuple[str, int], ...]], ...]:
    text = resources.files("graspgen.body").joinpath("data/smplx_markerset.json").read_text()
    groups = []
    for group in json.loads(text)["markersets"]:
        # JSON objects keep file order in Python's json module.
        groups.append((group["type"], float(group["distance_from_skin"]), tuple(group["indices"].items())))
    return tuple(groups)


@cache
def load_marker_set(name: str = "f15_p22") -> MarkerSet:
    """Load a marker set by name (``"f15_p22"``, 143 markers, or ``"f0_p5"``, 79 markers).

    Raises:
        KeyError: for an unknown name, listing the known ones.

    Loaded sets are cached (the same object each time); ``right_hand`` is the right fingers and
    the right palm:

    >>> ms = load_marker_set()
    >>> len(ms), len(load_marker_set("f0_p5")), load_marker_set() is ms
    (143, 79, True)
    >>> ms.names[ms.index("RHEL")], int(ms.vertex_ids[ms.index("RHEL")])
    ('RHEL', 8634)
    >>> len(ms.right_hand), BODY_PARTS[int(ms.part_ids[ms.right_hand[0]])]
    (37, 'right_fingers')
    """
    if name not in MARKER_SETS:
        raise KeyError(f"unknown marker set {name!r}; known: {sorted(MARKER_SETS)}")
    by_type = {g[0]: g for g in _raw_groups()}
    names: list[str] = []
    vertex_ids: list[int] = []
    skin: list[float] = []
    group_members: dict[str, list[int]] = {}
    group_of: list[str] = []
    for group in MARKER_SETS[name]:
        _, distance, items = by_type[group]
        start = len(names)
        for key, vid in items:
            if group == "palm":
                key = f"palm_{key}"
            elif group == "palm_5":
                key = f"palm5_{key}"
            names.append(key)
            vertex_ids.append(int(vid))
            skin.append(distance)
            group_of.append(group)
        group_members[group] = list(range(start, len(names)))

    groups = {g: _indices(m) for g, m in group_members.items()}
    finger = group_members.get("finger", [])
    left_fingers = [i for i in finger if names[i].startswith("L")]
    right_fingers = [i for i in finger if names[i].startswith("R")]
    # Palm groups list the left palm first, then the right palm, in equal halves.
    palm_group = group_members.get("palm") or group_members["palm_5"]
    half = len(palm_group) // 2
    left_palm, right_palm = palm_group[:half], palm_group[half:]
    idx = {n: i for i, n in enumerate(names)}
    derived = {
        "left_fingers": left_fingers,
        "right_fingers": right_fingers,
        "fingers": finger,
        "left_palm": left_palm,
        "right_palm": right_palm,
        "palm": palm_group,
        # docs/conventions.md: the grasping hand is its fingers and its palm.
        "right_hand": right_fingers + right_palm,
        "left_hand": left_fingers + left_palm,
        "heels": [idx["LHEL"], idx["RHEL"]],
        "toes": [idx["LTOE"], idx["RTOE"]],
        "feet": [idx["LHEL"], idx["RHEL"], *group_members["foot"]],
    }
    groups.update({k: _indices(v) for k, v in derived.items()})

    part_of_group = {"body": "body", "foot": "foot", "head": "head", "face": "face", "eyelids": "eyelids"}
    part_ids = []
    for i, group in enumerate(group_of):
        if group in part_of_group:
            part = part_of_group[group]
        else:  # finger, hand, palm, palm_5 markers go to their hand side
            left = i in left_fingers or i in left_palm or (group == "hand" and names[i].startswith("L"))
            kind = "fingers" if group == "finger" else "palm"
            part = f"{'left' if left else 'right'}_{kind}"
        part_ids.append(BODY_PARTS.index(part))

    return MarkerSet(
        name=name,
        names=names,
        vertex_ids=torch.tensor(vertex_ids, dtype=torch.long),
        groups=groups,
        part_ids=torch.tensor(part_ids, dtype=torch.long),
        distance_from_skin=torch.tensor(skin, dtype=torch.float32),
    )
