"""GridSDF against the exact MeshSDF: ≤ 1 mm within 2 cm of a sphere, a box and a thin plate;
gradients, outside-the-grid fallback, the .npz cache and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspgen.geometry.grid_sdf import GridSDF
from graspgen.geometry.sdf import MeshSDF

MESHES = {
    "sphere": lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.05),
    "box": lambda: trimesh.creation.box((0.08, 0.06, 0.04)),
    "thin plate": lambda: trimesh.creation.box((0.08, 0.08, 0.006)),
}


def _near_surface(mesh, n: int, band: float, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    points, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    points = points + rng.uniform(-band, band, (n, 1)) * mesh.face_normals[face] + rng.normal(0, 0.003, (n, 3))
    return torch.tensor(points, dtype=torch.float32)


@pytest.fixture(scope="module")
def grids():
    return {name: (make(), GridSDF.from_mesh(make())) for name, make in MESHES.items()}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_within_1mm_of_exact_near_the_surface(grids, name):
    mesh, grid = grids[name]
    exact = MeshSDF.from_trimesh(mesh)
    points = _near_surface(mesh, 5000, band=0.02)
    reference = exact(points)
    near = reference.abs() <= 0.02
    assert near.sum() > 4000
    error = (grid(points) - reference)[near].abs()
    assert float(error.max()) <= 1e-3, f"{name}: max error {float(error.max()) * 1000:.3f} mm"
    # Signs agree away from the surface (> 1 mm).
    far = reference.abs() > 1e-3
    assert torch.equal(torch.sign(grid(points)[far]), torch.sign(reference[far]))


def test_gradient_is_the_surface_normal(grids):
    _, grid = grids["sphere"]
    direction = torch.nn.functional.normalize(torch.randn(200, 3), dim=-1)
    points = (direction * 0.06).requires_grad_(True)
    d = grid(points)
    assert torch.allclose(d.detach(), torch.full_like(d, 0.01), atol=5e-4)
    (grad,) = torch.autograd.grad(d.sum(), points)
    cos = (torch.nn.functional.normalize(grad, dim=-1) * direction).sum(-1)
    assert float(cos.min()) > 0.99


def test_outside_the_grid_distance_to_box_plus_boundary_value(grids):
    _, grid = grids["sphere"]
    far = torch.tensor([[1.0, 0.0, 0.0], [0.0, -2.0, 0.5]], requires_grad=True)
    d = grid(far)
    true = far.detach().norm(dim=-1) - 0.05
    assert (d.detach() >= true - 1e-3).all()  # an upper bound of the true distance
    assert torch.allclose(d.detach(), true, rtol=0.1)
    d.sum().backward()
    assert torch.isfinite(far.grad).all() and (far.grad.norm(dim=-1) > 0.5).all()
    # Continuous across the grid boundary.
    hi = grid.upper_corner
    inside, outside = hi - 1e-5, hi + 1e-5
    assert abs(float(grid(inside[None])) - float(grid(outside[None]))) < 1e-4


def test_query_shapes_dtype_and_no_nan_gradient_inside(grids):
    _, grid = grids["box"]
    points = torch.zeros(4, 5, 3, dtype=torch.float64, requires_grad=True)
    d = grid(points)
    assert d.shape == (4, 5) and d.dtype == torch.float64
    assert torch.allclose(d, torch.full_like(d, -0.02), atol=1e-3)
    d.sum().backward()
    assert torch.isfinite(points.grad).all()


def test_cache_round_trip_and_cached(tmp_path, grids, monkeypatch):
    mesh, grid = grids["box"]
    path = grid.save(tmp_path / "box_sdf.npz")
    again = GridSDF.load(path)
    points = _near_surface(mesh, 100, 0.02)
    assert torch.equal(again(points), grid(points))
    with np.load(path, allow_pickle=False) as f:
        assert str(f["format"]) == "graspgen-grid-sdf/1"

    # cached() loads the file that is there: a grid no rebuild of the mesh would give (every
    # value 1 cm more) comes back bit for bit, the build is never called and the file is untouched
    marked = GridSDF(grid.values + 0.01, grid.origin, grid.spacing).save(tmp_path / "marked_sdf.npz")
    stamp, data = marked.stat().st_mtime_ns, marked.read_bytes()

    def no_build(*args, **kwargs):
        raise AssertionError("GridSDF.cached rebuilt a grid that was on disk")

    with monkeypatch.context() as m:
        m.setattr(GridSDF, "from_mesh", no_build)
        loaded = GridSDF.cached(mesh, marked)
    assert torch.equal(loaded.values, grid.values + 0.01)
    assert torch.equal(loaded.origin, grid.origin) and loaded.spacing == grid.spacing
    assert marked.stat().st_mtime_ns == stamp and marked.read_bytes() == data

    # and builds (once) and saves where there is no file yet
    calls = []
    build = GridSDF.from_mesh.__func__

    def counted(cls, *args, **kwargs):
        calls.append(args)
        return build(cls, *args, **kwargs)

    monkeypatch.setattr(GridSDF, "from_mesh", classmethod(counted))
    fresh = tmp_path / "fresh_sdf.npz"
    built = GridSDF.cached(mesh, fresh, resolution=20)
    assert len(calls) == 1 and fresh.is_file()
    assert torch.equal(GridSDF.cached(mesh, fresh, resolution=20).values, built.values) and len(calls) == 1


def test_from_vertices_faces_pair_and_resolution():
    mesh = MESHES["box"]()
    grid = GridSDF.from_mesh((mesh.vertices, mesh.faces), resolution=20)
    assert max(grid.values.shape) <= 21 + 4
    assert abs(float(grid(torch.zeros(1, 3))) + 0.02) < 2e-3


def test_bad_input(tmp_path):
    with pytest.raises(TypeError, match="trimesh.Trimesh or a"):
        GridSDF.from_mesh("mesh.obj")
    with pytest.raises(ValueError, match=r"vertices must have shape \(V, 3\)"):
        GridSDF.from_mesh((np.zeros((4, 2)), np.zeros((1, 3), dtype=int)))
    with pytest.raises(ValueError, match="NaN"):
        GridSDF.from_mesh((np.full((3, 3), np.nan), np.array([[0, 1, 2]])))
    grid = GridSDF(np.zeros((2, 2, 2)), np.zeros(3), 0.1)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        grid(torch.zeros(4, 2))
    with pytest.raises(FileNotFoundError, match="no such grid SDF file"):
        GridSDF.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, values=np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="format"):
        GridSDF.load(bad)
