import numpy as np
import pytest
import trimesh

from graspgen.geometry import sample_surface, signed_distance


def test_sphere_signed_distance_sign_and_magnitude():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.1)
    pts = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.2, 0.0], [0.0, 0.0, -0.13]])
    d = signed_distance(sphere, pts)
    np.testing.assert_allclose(d, [-0.1, -0.05, 0.1, 0.03], atol=5e-4)  # icosphere facets are ~0.3 mm inside


def test_box_signed_distance_known_points():
    box = trimesh.creation.box(extents=(0.2, 0.4, 0.6))
    pts = np.array([[0.0, 0.0, 0.0], [0.09, 0.0, 0.0], [0.3, 0.0, 0.0], [0.2, 0.3, 0.0]])
    expected = [-0.1, -0.01, 0.2, np.hypot(0.1, 0.1)]
    np.testing.assert_allclose(signed_distance(box, pts), expected, atol=1e-9)


def test_signed_distance_keeps_tensor_type_and_shape():
    torch = pytest.importorskip("torch")
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    pts = torch.zeros(2, 3, 3, dtype=torch.float32)
    d = signed_distance(box, pts)
    assert isinstance(d, torch.Tensor) and d.shape == (2, 3) and d.dtype == torch.float32
    assert torch.allclose(d, torch.full((2, 3), -0.5))


def test_sample_surface_is_seeded_on_surface_and_area_weighted():
    box = trimesh.creation.box(extents=(1.0, 1.0, 0.01))  # almost all area on the two big faces
    p1, n1 = sample_surface(box, 4096, seed=3)
    p2, n2 = sample_surface(box, 4096, seed=3)
    p3, _ = sample_surface(box, 4096, seed=4)
    assert p1.shape == (4096, 3) and n1.shape == (4096, 3) and p1.dtype == np.float32
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(n1, n2)
    assert not np.array_equal(p1, p3)
    np.testing.assert_allclose(np.abs(signed_distance(box, p1)), 0.0, atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(n1, axis=1), 1.0, atol=1e-6)
    big_faces = np.abs(n1[:, 2]) > 0.99
    assert big_faces.mean() > 0.95
    # normals point outward: moving along them leaves the box
    assert (signed_distance(box, p1 + 0.001 * n1) > 0).all()


def test_zero_area_faces_do_not_change_the_distance():
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
    vertices = np.vstack([box.vertices, [[0.1, 0.1, 0.0], [0.1, 0.1, 0.05]]])
    faces = np.vstack([box.faces, [[8, 9, 9], [8, 8, 9], [0, 1, 1]]])  # zero-area slivers on the surface
    with_slivers = trimesh.Trimesh(vertices, faces, process=False)
    assert not with_slivers.nondegenerate_faces().all()
    pts = np.random.default_rng(0).uniform(-0.3, 0.3, (200, 3))
    np.testing.assert_allclose(signed_distance(with_slivers, pts), signed_distance(box, pts), atol=1e-9)
