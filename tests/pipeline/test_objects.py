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
