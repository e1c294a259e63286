"""The scene checks that need no model: size, up axis, floor, height, a start inside the object."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
import trimesh

from graspgen.pipeline import GraspObject
from graspgen.pipeline.placement import HEIGHT_MARGIN, object_height_warning, soft_standing_body, standing_pose
from graspgen.pipeline.scene import (
    MAX_SIZE_FACTOR,
    MIN_OBJECT_SIZE,
    TRAINING_OBJECT_SIZE,
    ObjectBelowFloorError,
    ObjectHeightError,
    ObjectSizeError,
    SceneError,
    check_below_floor,
    check_object_height,
    check_object_size,
    check_up_axis,
    object_extents,
    start_inside_object,
    supported_heights,
)
from graspgen.synthetic.objects import OBJECT_KINDS, make_object

LO, HI = TRAINING_OBJECT_SIZE


class _Edge:
    """A stand-in for ``np.random.Generator`` whose every draw is the low (or high) end: every
    synthetic dimension grows with its draws, so these give each kind's smallest and largest."""

    def __init__(self, high: bool) -> None:
        self.high = high

    def uniform(self, low: float, high: float) -> float:
        return high if self.high else low


def test_the_training_size_range_is_the_generators():
    sizes = {
        (kind, high): float(make_object(kind, kind, _Edge(high)).mesh().extents.max())
        for kind in OBJECT_KINDS
        for high in (False, True)
    }
    assert min(sizes.values()) == pytest.approx(LO, abs=0.002), sizes
    assert max(sizes.values()) == pytest.approx(HI, abs=0.002), sizes
    # random draws (what the builder makes) lie inside the extremes
    rng = np.random.default_rng(7)
    for kind in OBJECT_KINDS:
        size = float(make_object(kind, kind, rng).mesh().extents.max())
        assert LO - 0.002 <= size <= HI + 0.002, (kind, size)


def test_sizes_inside_the_training_range_pass_and_the_forms_agree():
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.12))
    obj = GraspObject.from_mesh(box)
    for form in (obj, box, box.vertices, torch.tensor([0.1, 0.06, 0.12]), 0.12):
        assert check_object_size(form, "box") is None
        assert float(object_extents(form).max()) == pytest.approx(0.12)
    assert object_extents(obj).tolist() == pytest.approx([0.1, 0.06, 0.12])
    assert check_object_size(LO) is None and check_object_size(HI) is None


@pytest.mark.parametrize("size", [MIN_OBJECT_SIZE, 0.03, LO - 0.001, HI + 0.001, 0.4, MAX_SIZE_FACTOR * HI])
def test_moderately_outside_the_range_warns_with_the_size_and_the_range(size):
    note = check_object_size(size, "thing")
    assert note is not None and note.startswith(f"object thing: largest side {size:.3g} m"), note
    assert "7.0–27.1 cm" in note
    assert ("smaller" in note) == (size < LO) and ("larger" in note) == (size > HI)


def test_the_centimetre_mug_is_refused_naming_the_unit():
    mug = trimesh.creation.cylinder(radius=4.0, height=10.0)  # a mug written in cm, read as metres
    with pytest.raises(ObjectSizeError) as info:
        check_object_size(mug, "mug")
    message = str(info.value)
    assert message.startswith("object mug: largest side 10 m") and "more than 2.5× the largest training" in message
    assert "7.0–27.1 cm" in message and "refused above 0.68 m" in message
    assert "it looks like centimetres: pass --units cm / units='cm' (it would be 10.0 cm)" in message
    assert isinstance(info.value, SceneError) and isinstance(info.value, ValueError)


def test_a_millimetre_mesh_is_told_millimetres():
    with pytest.raises(
        ObjectSizeError, match=r"looks like millimetres: pass --units mm / units='mm' \(it would be 12.0"
    ):
        check_object_size(120.0, "cup")


@pytest.mark.parametrize("size", [1.0, MAX_SIZE_FACTOR * HI + 0.01, 1.65])
def test_too_large_without_a_unit_that_explains_it(size):
    with pytest.raises(ObjectSizeError) as info:
        check_object_size(trimesh.creation.box(extents=(size, size, size)), "cube")
    message = str(info.value)
    assert "more than 2.5×" in message and "looks like" not in message, message
    assert "check the mesh's units and scale" in message


@pytest.mark.parametrize("size", [0.01, 0.005, MIN_OBJECT_SIZE - 0.001, 0.0001])
def test_too_small_is_refused(size):
    with pytest.raises(ObjectSizeError, match=r"smaller than 2\.0 cm \(refused"):
        check_object_size(trimesh.creation.box(extents=(size, size, size)), "bead")


def test_a_non_finite_size_is_refused():
    with pytest.raises(ObjectSizeError, match="not finite"):
        check_object_size(float("inf"))


def _y_up_box() -> np.ndarray:
    """A box 8 × 14 × 6 cm written y-up: it stands on y = 0, centred in x and z."""
    box = trimesh.creation.box(extents=(0.08, 0.14, 0.06))
    return np.asarray(box.vertices) + [0.0, 0.07, 0.0]


def test_a_y_up_mesh_gets_the_hint_and_z_up_meshes_do_not():
    hint = check_up_axis(_y_up_box())
    assert hint is not None and "pass --up y / up='y'" in hint and "lowest y is 0.000 m" in hint, hint
    # tallest along y, centred (not standing on y = 0)
    tall = np.asarray(trimesh.creation.box(extents=(0.06, 0.2, 0.06)).vertices)
    assert "tallest along y" in check_up_axis(torch.from_numpy(tall))
    # z-up: standing on the floor, centred at the origin (a cube: no axis is tallest), on a table
    box = np.asarray(trimesh.creation.box(extents=(0.08, 0.06, 0.14)).vertices)
    for v in (box + [0, 0, 0.07], box, box + [0.3, 0.2, 0.8], np.asarray(trimesh.creation.box().vertices)):
        assert check_up_axis(v) is None, v.min(0)
    # the same box turned z-up (x, y, z) → (x, −z, y) stands on the floor: no hint
    v = _y_up_box()
    assert check_up_axis(np.stack([v[:, 0], -v[:, 2], v[:, 1]], 1)) is None


def test_below_the_floor_names_the_hint_or_how_to_place_it():
    v = _y_up_box()
    with pytest.raises(ObjectBelowFloorError) as info:
        check_below_floor(v, check_up_axis(v))
    message = str(info.value)
    assert message.startswith("the object lies below the floor (lowest surface point z = -0.030 m;"), message
    assert "--up y" in message and "up='y'" in message
    centred = np.asarray(trimesh.creation.box(extents=(0.1, 0.1, 0.1)).vertices)
    with pytest.raises(ObjectBelowFloorError, match=r"z = -0\.050 m.*--object-position X Y Z / position="):
        check_below_floor(centred, check_up_axis(centred))
    check_below_floor(centred + [0, 0, 0.05 - 0.019])  # within the 2 cm tolerance
    obj = GraspObject.from_mesh(trimesh.creation.box(extents=(0.1, 0.1, 0.1)), position=(0, 0, 0.8))
    check_below_floor(obj)


def test_the_refused_heights_are_exactly_the_warned_ones():
    for low, high in ((0.6, 1.2), (0.3, 1.6)):
        for z in np.arange(-0.2, 2.0, 0.0025):
            warned = object_height_warning(float(z), (low, high)) is not None
            try:
                check_object_height(float(z), (low, high))
                refused = False
            except ObjectHeightError:
                refused = True
            assert refused == warned, (low, high, z)
    assert supported_heights((0.6, 1.2)) == pytest.approx((0.6 - HEIGHT_MARGIN, 1.2 + HEIGHT_MARGIN))


@pytest.mark.parametrize(("z", "where"), [(0.05, "floor"), (0.3, "floor"), (1.6, "shelves"), (2.5, "shelves")])
def test_heights_outside_are_refused_with_the_supported_range(z, where):
    with pytest.raises(ObjectHeightError) as info:
        check_object_height(z, (0.6, 1.2))
    message = str(info.value)
    assert f"object centroid height {z:.3f} m is outside the supported 0.450–1.350 m" in message, message
    assert "0.600–1.200 m ± 0.150 m" in message and "not supported yet" in message and where in message
    assert "--object-position" in message and "\n" not in message


def _body_at(xy) -> tuple[torch.Tensor, torch.Tensor]:
    joints, markers = soft_standing_body()
    shift = torch.tensor([float(xy[0]), float(xy[1]), 0.0])
    return joints + shift, markers + shift


def test_a_start_inside_a_large_object_is_found_and_one_a_metre_away_is_not():
    cube = GraspObject.from_mesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), position=(0, 0, 0), name="cube")
    joints, markers = _body_at((0.0, 0.0))
    note = start_inside_object(cube, joints, markers)
    # computed another way: the markers and joints inside the cube's volume; the distance to its
    # 2048 points (about 2 cm apart on a 1 m cube) reads a point near a face up to ~2 cm deeper

    def count(x, depth):
        inner = 0.5 - depth
        return int(((x[:, :2].abs() < inner).all(1) & ((x[:, 2] - 0.5).abs() < inner)).sum())

    assert note is not None and note.startswith("the start body stands inside the object cube: "), note
    found = re.search(r": (\d+) of 143 start markers and (\d+) of 22 start joints are more than 1.0 cm inside", note)
    assert found, note
    for n, x in zip(map(int, found.groups()), (markers, joints), strict=True):
        assert count(x, 0.03) <= n <= count(x, 0.0), (n, count(x, 0.03), count(x, 0.0))
    assert int(found.group(1)) > 50 and int(found.group(2)) > 5
    depth = float(re.search(r"up to (\d+\.\d) cm deep", note).group(1)) / 100
    deepest = float(torch.cat([markers, joints]).sub(torch.tensor([0.0, 0.0, 0.5])).abs().amax(1).min())
    assert depth == pytest.approx(0.5 - deepest, abs=0.03)
    assert "cm deep" in note
    # a standing start 1 m from the surface (1.5 m from the centroid) is not inside
    assert start_inside_object(cube, *standing_pose(cube.centroid, 1.5)) is None
    assert start_inside_object(cube, *_body_at((1.5, 0.0))) is None


def test_a_mug_at_the_pelvis_holds_a_joint_and_a_mug_a_metre_away_does_not():
    pelvis = soft_standing_body()[0][0]
    mug = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=32)
    at = GraspObject.from_mesh(mug, position=(0.0, 0.0, float(pelvis[2]) - 0.05))
    joints, markers = _body_at((0.0, 0.0))
    note = start_inside_object(at, joints, markers)
    assert note is not None and "1 of 22 start joints" in note and "markers" not in note.split(":")[1], note
    away = GraspObject.from_mesh(mug, position=(1.0, 0.0, float(pelvis[2]) - 0.05))
    assert start_inside_object(away, joints, markers) is None
    assert start_inside_object(away, joints, None) is None and start_inside_object(at, None, markers) is None


def test_the_worst_of_several_starts_is_named_and_shapes_are_checked():
    cube = GraspObject.from_mesh(trimesh.creation.box(extents=(1.0, 1.0, 1.0)), position=(0, 0, 0))
    outside, inside = _body_at((2.0, 0.0)), _body_at((0.0, 0.0))
    joints = torch.stack([outside[0], inside[0], outside[0]])
    markers = torch.stack([outside[1], inside[1], outside[1]])
    note = start_inside_object(cube, joints, markers)
    assert "the object (start pose 1 of 3)" in note, note
    assert start_inside_object(cube, joints[[0, 2]], markers[[0, 2]]) is None
    with pytest.raises(ValueError, match=r"start_joints must be \(22, 3\) or \(S, 22, 3\), got shape \(21, 3\)"):
        start_inside_object(cube, joints[0, :21])
    with pytest.raises(ValueError, match="same S"):
        start_inside_object(cube, joints, markers[:2])
    with pytest.raises(ValueError, match="needs start_joints"):
        start_inside_object(cube, None, None)
