"""MeshSDF against trimesh's exact signed distance, analytic shapes, gradients and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspgen.geometry.sdf import MeshSDF, closest_point_on_triangles


def _near_surface_points(mesh: trimesh.Trimesh, n: int, band: float, seed: int = 0) -> np.ndarray:
    """Surface samples pushed along their normals by up to ``band`` either way, plus jitter."""
    rng = np.random.default_rng(seed)
    points, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    offset = rng.uniform(-band, band, (n, 1)) * mesh.face_normals[face]
    return points + offset + rng.normal(0.0, 0.002, (n, 3))


MESHES = {
    "box": lambda: trimesh.creation.box((0.10, 0.20, 0.05)),
    "torus": lambda: trimesh.creation.torus(0.06, 0.02, major_sections=24, minor_sections=12),
    "capsule": lambda: trimesh.creation.capsule(0.10, 0.03, count=[16, 16]),
    "cylinder": lambda: trimesh.creation.cylinder(0.04, 0.12, sections=20),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_matches_trimesh_within_5cm(name):
    mesh = MESHES[name]()
    sdf = MeshSDF.from_trimesh(mesh)
    points = _near_surface_points(mesh, 400, band=0.045)
    reference = -trimesh.proximity.signed_distance(mesh, points)  # trimesh: positive inside
    ours = sdf(torch.tensor(points, dtype=torch.float64).float()).double().numpy()
    assert np.abs(ours - reference).max() < 1e-4  # the issue asks for ≤ 1 mm; float32 gives ~1e-5


def test_exact_at_sharp_box_features():
    """Edges and corners are where interpolated grids fail; here the result is exact."""
    sdf = MeshSDF.from_trimesh(trimesh.creation.box((0.2, 0.2, 0.2)))
    points = torch.tensor(
        [
            [0.13, 0.13, 0.0],  # beyond an edge: sqrt(2)·0.03
            [0.13, 0.13, 0.13],  # beyond a corner: sqrt(3)·0.03
            [0.0, 0.0, 0.0],  # centre: −0.1
            [0.09, 0.0, 0.0],  # inside near a face: −0.01
            [0.095, 0.095, 0.0],  # inside on the medial plane of an edge: −0.005
        ]
    )
    expected = torch.tensor([2**0.5 * 0.03, 3**0.5 * 0.03, -0.1, -0.01, -0.005])
    torch.testing.assert_close(sdf(points), expected, atol=1e-6, rtol=0)


def test_sphere_at_known_points_and_radial_gradient():
    radius = 0.05
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    sdf = MeshSDF.from_trimesh(mesh)
    rng = np.random.default_rng(1)
    directions = rng.normal(size=(200, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = rng.uniform(0.01, 0.1, size=(200, 1))
    points = torch.tensor(directions * radii, dtype=torch.float32, requires_grad=True)
    d = sdf(points)
    # A subdivision-3 icosphere deviates from the true sphere by < 0.3 mm.
    np.testing.assert_allclose(d.detach().numpy(), radii[:, 0] - radius, atol=3e-4)
    assert float(sdf(torch.zeros(1, 3))) == pytest.approx(-radius, abs=3e-4)
    (grad,) = torch.autograd.grad(d.sum(), points)
    cosine = (grad * torch.tensor(directions, dtype=torch.float32)).sum(-1)
    assert cosine.min() > 0.98  # outward radial (faceting tilts it a little)
    torch.testing.assert_close(grad.norm(dim=-1), torch.ones(200), atol=1e-5, rtol=0)


def test_gradient_matches_finite_differences():
    mesh = MESHES["torus"]()
    sdf = MeshSDF.from_trimesh(mesh).double()
    points = torch.tensor(_near_surface_points(mesh, 50, band=0.02, seed=3), requires_grad=True)
    (grad,) = torch.autograd.grad(sdf(points).sum(), points)
    eps = 1e-6
    numeric = torch.stack(
        [(sdf(points.detach() + eps * e) - sdf(points.detach() - eps * e)) / (2 * eps) for e in torch.eye(3).double()],
        dim=-1,
    )
    torch.testing.assert_close(grad, numeric, atol=1e-4, rtol=0)


def test_nonconvex_signs_and_shapes():
    mesh = trimesh.creation.torus(0.06, 0.02, major_sections=32, minor_sections=16)
    sdf = MeshSDF.from_trimesh(mesh)
    points = torch.tensor([[0.0, 0.0, 0.0], [0.06, 0.0, 0.0], [0.0, 0.06, 0.03]]).reshape(1, 3, 3).expand(2, 3, 3)
    d = sdf(points)
    assert d.shape == (2, 3)
    assert d[0, 0] > 0.035  # the hole is outside
    assert d[0, 1] < -0.019  # the middle of the tube is inside
    assert d[0, 2] > 0  # above the tube
    assert sdf(torch.zeros(0, 3)).shape == (0,)


def test_far_points_are_exact_and_leaf_size_changes_nothing():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    rng = np.random.default_rng(2)
    directions = rng.normal(size=(100, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * rng.uniform(0.1, 2.0, size=(100, 1))  # 5 cm to 2 m away
    exact = -trimesh.proximity.signed_distance(mesh, points)
    query = torch.tensor(points, dtype=torch.float64)
    results = [MeshSDF.from_trimesh(mesh, leaf_size=k).double()(query).numpy() for k in (2, 3, 16, 1000)]
    for ours in results:
        np.testing.assert_allclose(ours, exact, atol=1e-7, rtol=0)  # buffers are float32
    with pytest.raises(ValueError, match="leaf_size"):
        MeshSDF.from_trimesh(mesh, leaf_size=1)


def test_chunked_queries_equal_one_chunk():
    mesh = MESHES["capsule"]()
    points = torch.tensor(_near_surface_points(mesh, 300, band=0.05), dtype=torch.float32)
    whole = MeshSDF.from_trimesh(mesh)(points)
    chunked = MeshSDF.from_trimesh(mesh, chunk_size=7)(points)
    torch.testing.assert_close(whole, chunked, atol=0, rtol=0)


def test_float64_and_device_move_keep_results():
    mesh = MESHES["box"]()
    sdf = MeshSDF.from_trimesh(mesh)
    points = torch.tensor(_near_surface_points(mesh, 50, band=0.03), dtype=torch.float32)
    d32 = sdf(points)
    sdf64 = sdf.to(torch.float64)
    d64 = sdf64(points.double())
    assert d64.dtype == torch.float64
    torch.testing.assert_close(d64.float(), d32, atol=1e-5, rtol=0)
    assert sdf.to("cpu")(points).shape == (50,)


def test_numpy_and_torch_inputs_agree():
    mesh = MESHES["box"]()
    a = MeshSDF(mesh.vertices, mesh.faces)
    b = MeshSDF(torch.tensor(mesh.vertices), torch.tensor(mesh.faces))
    p = torch.rand(20, 3) * 0.2 - 0.1
    torch.testing.assert_close(a(p), b(p))


def test_closest_point_on_triangle_regions():
    a, b, c = torch.tensor([0.0, 0, 0]), torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 1, 0])
    points = torch.tensor([[0.2, 0.2, 1.0], [-1.0, -1.0, 0.0], [2.0, -0.5, 0.0], [0.5, -1.0, 0.0], [1.0, 1.0, 0.0]])
    closest, feature = closest_point_on_triangles(points, a.expand(5, 3), b.expand(5, 3), c.expand(5, 3))
    expected = torch.tensor([[0.2, 0.2, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.0, 0.0], [0.5, 0.5, 0.0]])
    torch.testing.assert_close(closest, expected)
    assert feature.tolist() == [0, 1, 2, 4, 5]  # face, vertex a, vertex b, edge ab, edge bc


@pytest.mark.parametrize(
    "vertices, faces, match",
    [
        (np.zeros((4, 2)), np.zeros((1, 3), dtype=int), "vertices must have shape"),
        (np.zeros((4, 3)), np.zeros((0, 3), dtype=int), "faces must have shape"),
        (np.zeros((4, 3)), np.array([[0, 1, 7]]), "face indices"),
        (np.full((3, 3), np.nan), np.array([[0, 1, 2]]), "NaN"),
    ],
)
def test_bad_mesh_raises(vertices, faces, match):
    with pytest.raises(ValueError, match=match):
        MeshSDF(vertices, faces)


def test_bad_points_raise():
    sdf = MeshSDF.from_trimesh(MESHES["box"]())
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        sdf(torch.zeros(5, 2))
    with pytest.raises(ValueError, match="floating"):
        sdf(torch.zeros(5, 3, dtype=torch.long))
