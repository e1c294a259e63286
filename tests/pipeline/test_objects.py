"""GraspObject's input checks: meshes with NaN/inf vertices, point clouds, too few points."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspgen.pipeline import GraspObject
from graspgen.pipeline.objects import MIN_OBJECT_POINTS


def box_with_bad_vertices(value: float, rows=(2, 5)) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.12))
    vertices = box.vertices.copy()
    vertices[list(rows)] = value
    return trimesh.Trimesh(vertices, box.faces, process=False)


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_a_mesh_file_with_non_finite_vertices_is_named_with_the_bad_vertices(value, suffix, tmp_path):
    path = tmp_path / f"broken{suffix}"
    box_with_bad_vertices(value).export(path)
    with pytest.raises(ValueError) as info:
        GraspObject.from_mesh(path)
    message = str(info.value)
    assert str(path) in message and "2 of 8 vertices are NaN or inf (indices 2, 5)" in message, message
    assert "Probabilities" not in message


def test_a_trimesh_with_nan_vertices_shows_the_first_indices():
    rows = (0, 1, 3, 4, 6, 7)
    with pytest.raises(ValueError, match=r"6 of 8 vertices are NaN or inf \(indices 0, 1, 3, 4, 6, \.\.\.\)"):
        GraspObject.from_mesh(box_with_bad_vertices(float("nan"), rows))
    with pytest.raises(ValueError, match=r"object mesh lid: 1 of 8 vertices is NaN or inf \(indices 3\)"):
        GraspObject.from_mesh(box_with_bad_vertices(float("nan"), (3,)), name="lid")


def test_non_finite_points_or_normals_are_counted():
    points, normals = np.random.rand(600, 3), np.tile([0.0, 0.0, 1.0], (600, 1))
    points[[7, 40]] = np.nan
    with pytest.raises(ValueError, match=r"2 of 600 points are NaN or inf \(indices 7, 40\)"):
        GraspObject.from_points(points, normals)
    points[[7, 40]] = 0.0
    normals[9] = np.inf
    with pytest.raises(ValueError, match=r"1 of 600 normals is NaN or inf \(indices 9\)"):
        GraspObject.from_points(points, normals)


def test_too_few_points_are_refused_with_the_minimum():
    assert MIN_OBJECT_POINTS == 512
    for p in (3, MIN_OBJECT_POINTS - 1):
        points = torch.rand(p, 3)
        with pytest.raises(ValueError, match=rf"{p} surface points, shape \({p}, 3\); at least 512") as info:
            GraspObject.from_points(points, torch.nn.functional.normalize(points, dim=-1))
        assert "num_points=2048" in str(info.value)  # how to get more
    ok = GraspObject.from_points(torch.rand(MIN_OBJECT_POINTS, 3), torch.ones(MIN_OBJECT_POINTS, 3))
    assert ok.points.shape == (MIN_OBJECT_POINTS, 3)
    with pytest.raises(ValueError, match=r"num_points must be >= 512.*got 100"):
        GraspObject.from_mesh(trimesh.creation.box(), num_points=100)
    # a (points, normals) pair as generate takes it goes through the same check
    with pytest.raises(ValueError, match="at least 512"):
        GraspObject.coerce((np.random.rand(3, 3), np.ones((3, 3))))


def test_a_point_cloud_file_is_called_a_point_cloud(tmp_path):
    path = tmp_path / "scan.ply"
    trimesh.PointCloud(np.random.rand(3, 3)).export(path)
    with pytest.raises(ValueError) as info:
        GraspObject.from_mesh(path)
    message = str(info.value)
    assert str(path) in message and "a point cloud of 3 points" in message and "P >= 512" in message, message
    assert "empty mesh" not in message


def test_an_empty_mesh_says_what_it_has(tmp_path):
    path = tmp_path / "flat.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")  # one degenerate triangle: no area
    with pytest.raises(ValueError, match=r"flat\.obj: 3 vertices, 1 faces, area 0 m²: .*empty mesh"):
        GraspObject.from_mesh(path)


def _asymmetric_mesh() -> trimesh.Trimesh:
    """A box with one corner pulled out, so that a wrong axis or sign moves a vertex visibly."""
    box = trimesh.creation.box(extents=(2.0, 4.0, 6.0))
    vertices = box.vertices.copy()
    vertices[0] *= 1.5  # (-1, -2, -3) → (-1.5, -3, -4.5)
    return trimesh.Trimesh(vertices, box.faces, process=False)


@pytest.mark.parametrize(("units", "scale"), [("m", 1.0), ("cm", 0.01), ("mm", 0.001)])
@pytest.mark.parametrize("up", ["z", "y"])
def test_units_and_up_axis_bring_the_file_into_the_world(units, scale, up, tmp_path):
    mesh = _asymmetric_mesh()
    path = tmp_path / "part.ply"
    mesh.export(path)
    v = np.asarray(mesh.vertices) * scale
    if up == "y":  # +90° about x: x stays, y → z, z → −y
        v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    for source in (path, mesh):
        obj = GraspObject.from_mesh(source, units=units, up=up)
        assert obj.vertices.numpy() == pytest.approx(v.astype(np.float32), abs=1e-6)
        # the points lie on the moved surface and the normals point out of it (away from the centre)
        lo, hi = v.min(0), v.max(0)
        points = obj.points.numpy()
        assert (points >= lo - 1e-5).all() and (points <= hi + 1e-5).all()
        assert np.allclose(np.linalg.norm(obj.normals.numpy(), axis=1), 1.0, atol=1e-5)
        assert ((obj.normals.numpy() * (points - v.mean(0))).sum(1) > 0).mean() > 0.9


def test_position_places_the_turned_and_scaled_mesh():
    mesh = _asymmetric_mesh()  # written y-up in cm
    obj = GraspObject.from_mesh(mesh, units="cm", up="y", position=(0.3, 0.2, 0.8))
    v = obj.vertices.numpy()
    lo, hi = v.min(0), v.max(0)
    assert lo[2] == pytest.approx(0.8, abs=1e-6)  # the bottom of the turned mesh is on the table
    assert ((lo + hi) / 2)[:2] == pytest.approx([0.3, 0.2], abs=1e-6)
    # y-up → z-up: the file's 2.5 × 5 × 7.5 cm (x, y, z) is 2.5 wide, 7.5 deep (y) and 5 high (z)
    assert (hi - lo) == pytest.approx([0.025, 0.075, 0.05], abs=1e-6)


def test_points_take_units_and_up_too_and_coerce_passes_them():
    points = np.random.default_rng(0).normal(size=(600, 3))
    normals = points / np.linalg.norm(points, axis=1, keepdims=True)
    obj = GraspObject.from_points(points, normals, units="mm", up="y")
    turned = np.stack([points[:, 0], -points[:, 2], points[:, 1]], axis=1)
    assert obj.points.numpy() == pytest.approx((turned * 0.001).astype(np.float32), abs=1e-6)
    assert obj.normals.numpy() == pytest.approx(
        (turned / np.linalg.norm(turned, axis=1, keepdims=True)).astype(np.float32), abs=1e-5
    )
    same = GraspObject.coerce((points, normals), units="mm", up="y")
    assert torch.equal(same.points, obj.points)
    mesh = _asymmetric_mesh()
    assert torch.equal(GraspObject.coerce(mesh, units="cm").vertices, GraspObject.from_mesh(mesh, units="cm").vertices)
    with pytest.raises(ValueError, match=r"units='cm' / up='z' cannot be combined with a GraspObject"):
        GraspObject.coerce(obj, units="cm")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"units": "inch"}, r"units must be one of 'm', 'cm', 'mm' \(the mesh file's length unit\), got 'inch'"),
        ({"units": "M"}, r"units must be one of .*got 'M'"),
        ({"up": "x"}, r"up must be 'z' or 'y' \(the mesh file's up axis; the world is z-up\), got 'x'"),
    ],
)
def test_bad_units_or_up_axis_are_refused_before_the_file_is_read(kwargs, message, tmp_path):
    with pytest.raises(ValueError, match=message):
        GraspObject.from_mesh(tmp_path / "not_there.obj", **kwargs)  # not FileNotFoundError: checked first
    with pytest.raises(ValueError, match=message):
        GraspObject.from_points(np.ones((600, 3)), np.ones((600, 3)), **kwargs)
