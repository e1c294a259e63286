"""Point-cloud signed distances (the GraspPoseVAE's consistency terms): values, signs, gradients."""

from __future__ import annotations

import pytest
import torch

from graspgen.geometry.surface import marker_to_object_distance, object_to_marker_distance
from tests.stages.conftest import sphere_points


def test_signed_distances_on_a_sphere():
    radius = 0.05
    points, normals = sphere_points(1, 4096, radius)
    g = torch.Generator().manual_seed(3)
    direction = torch.nn.functional.normalize(torch.randn(1, 50, 3, generator=g), dim=-1)
    true = torch.linspace(-0.03, 0.1, 50)[None]  # signed: inside up to 3 cm, outside up to 10 cm
    markers = direction * (radius + true)[..., None]
    d = marker_to_object_distance(markers, points, normals)
    # exact up to the sample spacing (~1.5 mm on this sphere), sign always right away from the surface
    assert (d - true).abs().max() < 4e-3
    far = true.abs() > 4e-3
    assert torch.equal(torch.sign(d[far]), torch.sign(true[far]))
    # object → marker: one marker inside at the centre-ish, the point nearest to it is "negative"
    inner = torch.tensor([[[0.0, 0.0, 0.02]]])
    d_obj = object_to_marker_distance(points, normals, inner)
    top = points[0, :, 2].argmax()
    assert d_obj[0, top] < 0 and d_obj[0, top] == pytest.approx(-(radius - 0.02), abs=2e-3)
    # differentiable in the markers
    markers = markers.clone().requires_grad_(True)
    marker_to_object_distance(markers, points, normals).sum().backward()
    assert torch.isfinite(markers.grad).all() and markers.grad.abs().sum() > 0


def test_cached_neighbours_are_the_full_searchs_as_queries_move():
    from graspgen.geometry.surface import NearestNeighbours, nearest_points

    torch.manual_seed(0)
    points = torch.randn(2, 1024, 3) * 0.05
    cache = NearestNeighbours(points, k=8)
    query = torch.randn(2, 40, 3) * 0.1
    for _ in range(100):
        query = query + torch.randn_like(query) * 0.001
        assert torch.equal(cache(query).sort(-1).values, nearest_points(query, points, 8).sort(-1).values)
    assert 2 * 40 <= cache.searched < 100 * 2 * 40  # searched again only where a query moved too far
