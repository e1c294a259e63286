"""Supports (tables, shelves): the box distance against trimesh and dense surface samples, its
gradient, a mesh support against the box, footprints, top heights, the automatic table and the
``auto | none | HEIGHT | MESH`` forms with their errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import trimesh

from graspgen.geometry.mesh import signed_distance as trimesh_signed_distance
from graspgen.geometry.paths import convex_hull as convex_hull_2d
from graspgen.geometry.support import (
    BoxSupport,
    MeshSupport,
    Support,
    auto_table,
    support_from_spec,
)

TABLE = BoxSupport((0.3, -0.2), (1.2, 0.6), height=0.75, yaw=0.5)


def _box_mesh(support: BoxSupport) -> trimesh.Trimesh:
    """The same box built by trimesh: extents and a transform (another way than the class)."""
    c, s = math.cos(support.yaw), math.sin(support.yaw)
    transform = np.eye(4)
    transform[:2, :2] = [[c, -s], [s, c]]
    transform[:3, 3] = [*support.centre_xy, support.bottom + 0.5 * (support.height - support.bottom)]
    extents = (*support.size, support.height - support.bottom)
    return trimesh.creation.box(extents=extents, transform=transform)


def _points_around(n: int, seed: int = 0) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.uniform([-0.8, -1.0, -0.3], [1.4, 0.6, 1.2], (n, 3)))


def test_box_mesh_is_closed_outward_and_matches_trimesh():
    mesh = trimesh.Trimesh(TABLE.vertices.numpy(), TABLE.faces.numpy(), process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(1.2 * 0.6 * 0.75, rel=1e-5)  # positive: faces wound outward
    reference = _box_mesh(TABLE)
    np.testing.assert_allclose(np.sort(mesh.vertices, 0), np.sort(reference.vertices, 0), atol=1e-6)
    assert TABLE.vertices.dtype == torch.float32 and TABLE.faces.dtype == torch.int64


def test_box_distance_matches_trimesh_exactly():
    points = _points_around(3000)
    d = TABLE.signed_distance(points)
    reference = torch.as_tensor(trimesh_signed_distance(_box_mesh(TABLE), points.numpy()))
    assert (d < 0).any() and (d > 0).any()
    torch.testing.assert_close(d, reference, atol=1e-6, rtol=0)


def test_box_distance_outside_is_the_distance_to_dense_surface_samples_and_inside_is_the_face_depth():
    support = BoxSupport((0.0, 0.0), (0.4, 0.2), height=0.3, yaw=0.0)
    # Outside: the nearest of ~200k samples on the six faces (a 2 mm lattice), another way than the formula.
    g = np.arange(0, 1.0001, 0.005)
    a, b = np.meshgrid(g, g, indexing="ij")
    a, b = a.ravel(), b.ravel()
    lo, hi = np.array([-0.2, -0.1, 0.0]), np.array([0.2, 0.1, 0.3])
    samples = []
    for axis in range(3):
        u, v = [k for k in range(3) if k != axis]
        for side in (lo, hi):
            s = np.zeros((len(a), 3))
            s[:, axis] = side[axis]
            s[:, u] = lo[u] + a * (hi[u] - lo[u])
            s[:, v] = lo[v] + b * (hi[v] - lo[v])
            samples.append(s)
    samples = np.concatenate(samples)
    outside = np.array([[0.5, 0.0, 0.1], [0.3, 0.3, 0.5], [-0.25, -0.05, -0.1], [0.0, 0.4, 0.15]])
    nearest = np.min(np.linalg.norm(outside[:, None] - samples[None], axis=-1), axis=1)
    d = support.signed_distance(torch.from_numpy(outside)).numpy()
    assert (d > 0).all()
    np.testing.assert_allclose(d, nearest, atol=2e-3)
    assert d[0] == pytest.approx(0.3)  # straight out of the +x face
    assert d[1] == pytest.approx(math.sqrt(0.1**2 + 0.2**2 + 0.2**2))  # off the top corner
    # Inside, by hand: minus the distance to the nearest face.
    inside = torch.tensor([[0.0, 0.0, 0.15], [0.15, 0.0, 0.15], [0.0, 0.08, 0.2], [0.0, 0.0, 0.29]])
    torch.testing.assert_close(
        support.signed_distance(inside), torch.tensor([-0.1, -0.05, -0.02, -0.01]), atol=1e-6, rtol=0
    )


def test_slab_thickness_leaves_the_space_under_the_top_free():
    slab = BoxSupport((0.0, 0.0), (1.0, 0.5), height=0.8, thickness=0.04)
    d = slab.signed_distance(torch.tensor([[0.0, 0.0, 0.4], [0.0, 0.0, 0.78], [0.0, 0.0, 0.9]]))
    torch.testing.assert_close(d, torch.tensor([0.36, -0.02, 0.1]), atol=1e-6, rtol=0)
    assert slab.bottom == pytest.approx(0.76) and TABLE.bottom == 0.0


def test_box_distance_gradcheck_away_from_edges():
    # Points near the faces' middles, outside and inside, where the distance is smooth.
    rng = np.random.default_rng(1)
    local = np.concatenate([
        np.column_stack([rng.uniform(0.65, 0.9, 6), rng.uniform(-0.15, 0.15, 6), rng.uniform(0.2, 0.5, 6)]),
        np.column_stack([rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.1, 0.1, 6), rng.uniform(0.78, 1.0, 6)]),
        np.column_stack([rng.uniform(0.45, 0.55, 4), rng.uniform(-0.05, 0.05, 4), rng.uniform(0.3, 0.4, 4)]),
        np.column_stack([rng.uniform(0.8, 0.9, 4), rng.uniform(0.4, 0.5, 4), rng.uniform(0.3, 0.4, 4)]),  # off an edge
    ])  # fmt: skip
    c, s = math.cos(TABLE.yaw), math.sin(TABLE.yaw)
    world = np.column_stack([
        TABLE.centre_xy[0] + c * local[:, 0] - s * local[:, 1],
        TABLE.centre_xy[1] + s * local[:, 0] + c * local[:, 1],
        local[:, 2],
    ])  # fmt: skip
    points = torch.tensor(world, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(TABLE.signed_distance, (points,), eps=1e-6, atol=1e-7)
    # The gradient is a unit vector (an exact distance field), e.g. straight up above the top.
    (grad,) = torch.autograd.grad(TABLE.signed_distance(points).sum(), points)
    torch.testing.assert_close(grad.norm(dim=-1), torch.ones(len(points), dtype=torch.float64))
    torch.testing.assert_close(grad[6:12], torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).expand(6, 3))


def test_mesh_support_of_a_box_mesh_matches_the_box_within_the_grid_spacing():
    box = BoxSupport((0.1, 0.2), (0.5, 0.3), height=0.4, yaw=0.3)
    mesh_support = MeshSupport(box.vertices, box.faces, name="box", spacing=0.01, padding=0.08)
    assert mesh_support._grid is None  # built lazily, on the first query
    rng = np.random.default_rng(2)
    mesh = trimesh.Trimesh(box.vertices.numpy(), box.faces.numpy(), process=False)
    on, face = trimesh.sample.sample_surface(mesh, 2000, seed=2)
    near_surface = on + rng.uniform(-0.02, 0.02, (2000, 1)) * mesh.face_normals[face]
    points = np.concatenate([near_surface, rng.uniform([-0.3, -0.2, -0.05], [0.5, 0.6, 0.5], (2000, 3))])
    points = torch.from_numpy(points).float()
    d, reference = mesh_support.signed_distance(points), box.signed_distance(points)
    grid = mesh_support.grid
    in_grid = ((points >= grid.origin) & (points <= grid.upper_corner)).all(-1)
    near = in_grid & (reference.abs() <= mesh_support.band)
    assert near.sum() > 1500 and (~in_grid).sum() > 300
    # Within the band (where a body part touches or enters it): within half a grid cell.
    error = (d - reference).abs()
    assert float(error[near].max()) <= 0.5 * mesh_support.spacing, float(error[near].max())
    # Deeper in or farther out on the grid: the coarse grid, the right sign and within 2 cm.
    clear = in_grid & (reference.abs() > mesh_support.spacing)
    assert torch.equal(torch.sign(d[clear]), torch.sign(reference[clear]))
    assert float(error[in_grid].max()) <= 0.02
    # Beyond the grid: an upper bound, outside.
    assert bool((d[~in_grid] >= reference[~in_grid] - 1e-4).all()) and bool((d[~in_grid] > 0).all())
    mesh_support.signed_distance(points[:3])
    assert mesh_support.grid is grid  # built once
    # Gradients flow to the points (an optimiser pushes markers out of the support).
    p = torch.tensor([[0.1, 0.2, 0.45]], requires_grad=True)
    mesh_support.signed_distance(p).sum().backward()
    assert p.grad[0, 2] > 0.9


def test_footprints():
    corners = TABLE.footprint()
    c, s = math.cos(TABLE.yaw), math.sin(TABLE.yaw)
    expected = [
        [TABLE.centre_xy[0] + c * x - s * y, TABLE.centre_xy[1] + s * x + c * y]
        for x, y in ((-0.6, -0.3), (0.6, -0.3), (0.6, 0.3), (-0.6, 0.3))
    ]
    torch.testing.assert_close(corners, torch.tensor(expected, dtype=torch.float64))
    # Counter-clockwise: positive shoelace area equal to the table's.
    x, y = corners[:, 0], corners[:, 1]
    area = 0.5 * float((x * torch.roll(y, -1) - torch.roll(x, -1) * y).sum())
    assert area == pytest.approx(1.2 * 0.6)
    # A mesh's footprint is the convex hull of its vertices' xy: an L-shaped shelf → a pentagon.
    shelf = trimesh.util.concatenate([
        trimesh.creation.box((1.0, 0.3, 1.8), trimesh.transformations.translation_matrix((0.5, 0.15, 0.9))),
        trimesh.creation.box((0.3, 1.0, 1.8), trimesh.transformations.translation_matrix((0.15, 0.5, 0.9))),
    ])  # fmt: skip
    hull = MeshSupport.from_trimesh(shelf, name="shelf").footprint().numpy()
    np.testing.assert_allclose(hull, [[0, 0], [1, 0], [1, 0.3], [0.3, 1], [0, 1]], atol=1e-9)
    assert len(convex_hull_2d([[0, 0], [1, 1], [2, 2]])) == 2  # collinear: no polygon


def test_top_heights():
    inside = TABLE.footprint().mean(0)
    xy = torch.stack([inside, torch.tensor([5.0, 5.0], dtype=torch.float64)])
    assert TABLE.top_height(xy).tolist() == [0.75, -math.inf]
    assert TABLE.top_height(xy[None]).shape == (1, 2)
    # A two-board shelf (a 0.9 m board over a 0.4 m one): the top board where it covers, the
    # lower one where only it does; agrees with the box where the mesh is a box.
    shelf = trimesh.util.concatenate([
        trimesh.creation.box((1.0, 0.4, 0.03), trimesh.transformations.translation_matrix((0.0, 0.0, 0.885))),
        trimesh.creation.box((1.6, 0.4, 0.03), trimesh.transformations.translation_matrix((0.0, 0.0, 0.385))),
    ])  # fmt: skip
    support = MeshSupport.from_trimesh(shelf, name="shelf")
    heights = support.top_height(torch.tensor([[0.0, 0.0], [0.49, 0.19], [0.7, 0.0], [0.0, 0.5]]))
    torch.testing.assert_close(heights, torch.tensor([0.9, 0.9, 0.4, -math.inf]))
    box_mesh = MeshSupport(TABLE.vertices, TABLE.faces)
    rng = np.random.default_rng(3)
    xy = torch.from_numpy(rng.uniform([-0.6, -1.0], [1.2, 0.6], (500, 2)))
    a, b = TABLE.top_height(xy), box_mesh.top_height(xy)
    same = torch.isfinite(a) == torch.isfinite(b)
    assert same.float().mean() > 0.99  # points within float rounding of an edge may differ
    torch.testing.assert_close(b[torch.isfinite(a) & torch.isfinite(b)], a[torch.isfinite(a) & torch.isfinite(b)])


def test_to_dict_is_json_and_describes_the_support():
    import json

    d = json.loads(json.dumps(TABLE.to_dict()))
    assert d == {"type": "box", "name": "table", "centre_xy": [0.3, -0.2], "size": [1.2, 0.6], "height": 0.75,
                 "yaw": 0.5, "thickness": None}  # fmt: skip
    rebuilt = BoxSupport(d["centre_xy"], d["size"], d["height"], d["yaw"], d["thickness"])
    torch.testing.assert_close(rebuilt.vertices, TABLE.vertices)
    m = json.loads(json.dumps(MeshSupport(TABLE.vertices, TABLE.faces, name="t").to_dict()))
    assert m["type"] == "mesh" and m["name"] == "t" and m["num_faces"] == 12
    assert m["bounds"][0][2] == pytest.approx(0.0) and m["bounds"][1][2] == pytest.approx(0.75)
    assert isinstance(TABLE, Support) and "BoxSupport" in repr(TABLE)


def test_bad_boxes_and_meshes_raise_naming_the_input():
    with pytest.raises(ValueError, match="size"):
        BoxSupport((0, 0), (1.2, -0.6), height=0.8)
    with pytest.raises(ValueError, match="height"):
        BoxSupport((0, 0), height=0.0)
    with pytest.raises(ValueError, match="centre_xy"):
        BoxSupport((0, 0, 0), height=0.8)
    with pytest.raises(ValueError, match="thickness"):
        BoxSupport((0, 0), height=0.8, thickness=0.9)
    with pytest.raises(ValueError, match=r"points must be a floating tensor of shape \(\.\.\., 3\)"):
        TABLE.signed_distance(torch.zeros(4, 2))
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        TABLE.top_height(torch.zeros(4, 3))
    with pytest.raises(ValueError, match="face indices"):
        MeshSupport(TABLE.vertices, TABLE.faces + 8)
    with pytest.warns(UserWarning, match="not watertight"):
        MeshSupport(TABLE.vertices, TABLE.faces[:-1])


# ---- tables under objects --------------------------------------------------------------------


def _cup(centre=(0.0, 1.0), bottom: float = 0.8) -> torch.Tensor:
    """Points of a 8 cm wide, 12 cm tall cylinder standing at ``centre``, its base at ``bottom``."""
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.12, sections=24)
    mesh.apply_translation((*centre, bottom + 0.06))
    return torch.from_numpy(np.asarray(mesh.vertices))


def _local(table: BoxSupport, xy: np.ndarray) -> np.ndarray:
    c, s = math.cos(table.yaw), math.sin(table.yaw)
    rel = np.asarray(xy) - np.asarray(table.centre_xy)
    return np.stack([c * rel[..., 0] + s * rel[..., 1], -s * rel[..., 0] + c * rel[..., 1]], -1)


@pytest.mark.parametrize("toward", [(0.0, 0.0), (1.5, 2.0), (-1.0, 1.2)])
def test_auto_table_top_at_the_object_long_side_facing_the_person_near_edge_at_the_margin(toward):
    cup = _cup()
    table = auto_table(cup, torch.tensor(toward))
    assert isinstance(table, BoxSupport) and table.name == "auto table"
    assert table.height == pytest.approx(float(cup[:, 2].min()))
    assert table.size == (1.2, 0.6)
    # The table's depth axis (local y) points from the object to the person.
    u = np.asarray(toward) - np.array([0.0, 1.0])
    u /= np.linalg.norm(u)
    np.testing.assert_allclose([-math.sin(table.yaw), math.cos(table.yaw)], u, atol=1e-6)
    # The object's nearest point is 12 cm from the near edge (local y = +depth / 2), centred along it.
    local = _local(table, cup[:, :2].numpy())
    assert 0.3 - local[:, 1].max() == pytest.approx(0.12)
    assert local[:, 0].min() == pytest.approx(-local[:, 0].max())
    # The whole object stands on the table.
    assert torch.isfinite(table.top_height(cup[:, :2])).all()
    assert float(table.signed_distance(cup).min()) >= -1e-9


def test_auto_table_none_on_the_floor_centred_without_a_person_and_grown_for_a_big_object():
    assert auto_table(_cup(bottom=0.0), (0.0, 0.0)) is None
    assert auto_table(_cup(bottom=0.015), (0.0, 0.0)) is None  # within 2 cm of the floor
    assert auto_table(_cup(bottom=0.03), (0.0, 0.0)) is not None
    table = auto_table(_cup(), None)
    assert table.yaw == 0.0 and table.centre_xy == pytest.approx((0.0, 1.0))
    big = trimesh.creation.box((2.0, 0.9, 0.3))
    big.apply_translation((0.0, 1.5, 0.95))
    grown = auto_table(np.asarray(big.vertices), (0.0, 0.0))
    assert grown.size == pytest.approx((2.0 + 2 * 0.12, 0.9 + 2 * 0.12))
    with pytest.raises(ValueError, match=r"object_points must have shape \(P, 3\)"):
        auto_table(torch.zeros(5, 2), (0.0, 0.0))
    with pytest.raises(ValueError, match="toward_xy"):
        auto_table(_cup(), (0.0, 0.0, 1.0))


# ---- the user's forms --------------------------------------------------------------------------


def test_support_from_spec_forms(tmp_path):
    cup = _cup()
    assert support_from_spec(None, cup, (0.0, 0.0)) is None
    assert support_from_spec("none", cup, (0.0, 0.0)) is None
    assert support_from_spec(" None ", cup, (0.0, 0.0)) is None
    auto = support_from_spec("auto", cup, (0.0, 0.0))
    assert auto.to_dict() == auto_table(cup, (0.0, 0.0)).to_dict()
    assert support_from_spec("auto", _cup(bottom=0.0), (0.0, 0.0)) is None
    for spec in (0.79, "0.79", np.float64(0.79)):
        table = support_from_spec(spec, cup, (0.0, 0.0))
        assert isinstance(table, BoxSupport) and table.height == pytest.approx(0.79)
        assert table.centre_xy == pytest.approx(auto.centre_xy) and table.yaw == pytest.approx(auto.yaw)
    assert support_from_spec(TABLE, cup) is TABLE
    shelf = trimesh.creation.box((0.8, 0.4, 0.8))
    shelf.apply_translation((0.0, 1.0, 0.4))
    from_mesh = support_from_spec(shelf, cup, (0.0, 0.0))
    assert isinstance(from_mesh, MeshSupport)
    assert from_mesh.top_height(torch.tensor([[0.0, 1.0]])).item() == pytest.approx(0.8)
    path = tmp_path / "shelf.obj"
    shelf.export(path)
    from_file = support_from_spec(str(path), cup, (0.0, 0.0))
    assert isinstance(from_file, MeshSupport) and from_file.name == "shelf"
    torch.testing.assert_close(from_file.footprint(), from_mesh.footprint())
    assert isinstance(support_from_spec(path, cup, (0.0, 0.0)), MeshSupport)  # a pathlib.Path too


def test_support_from_spec_errors_name_the_value(tmp_path):
    cup = _cup()  # lowest point 0.8 m
    with pytest.raises(ValueError, match=r"support height 0\.7 m.*lowest point is at 0\.800 m.*float above"):
        support_from_spec("0.7", cup, (0.0, 0.0))
    with pytest.raises(ValueError, match=r"support height 0\.9 m.*0\.800 m.*sink into"):
        support_from_spec(0.9, cup, (0.0, 0.0))
    with pytest.raises(ValueError, match=r"support height -0\.5.*positive"):
        support_from_spec("-0.5", cup)
    with pytest.raises(ValueError, match=r"support 'table'.*auto\|none\|HEIGHT\|MESH"):
        support_from_spec("table", cup)
    with pytest.raises(ValueError, match=r"support 'missing\.obj'.*auto\|none\|HEIGHT\|MESH"):
        support_from_spec("missing.obj", cup)
    with pytest.raises(ValueError, match=r"no such mesh file"):
        support_from_spec(tmp_path / "missing.obj", cup)
    with pytest.raises(ValueError, match=r"support \[0\.8\] \(a list\).*auto\|none\|HEIGHT\|MESH"):
        support_from_spec([0.8], cup)
    with pytest.raises(ValueError, match=r"support True.*auto\|none\|HEIGHT\|MESH"):
        support_from_spec(True, cup)
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(ValueError, match=r"support mesh .*bad\.obj"):
        support_from_spec(str(bad), cup)
