"""Walking paths: shortest ways round convex obstacles, rounded corners, arc-length positions."""

import itertools

import numpy as np
import pytest

from graspgen.geometry.paths import (
    convex_hull,
    inflate_polygon,
    inside_polygon,
    path_length,
    point_at,
    round_corners,
    segment_enters_polygon,
    shortest_path,
    tangent_at,
)

BOX = np.array([[-0.6, -0.3], [0.6, -0.3], [0.6, 0.3], [-0.6, 0.3]])


def test_hull_is_counter_clockwise_and_drops_inner_points():
    rng = np.random.default_rng(0)
    pts = np.vstack([BOX, rng.uniform(-0.5, 0.5, (50, 2)) * [1, 0.5]])
    hull = convex_hull(pts)
    assert len(hull) == 4 and {tuple(p) for p in hull} == {tuple(p) for p in BOX}
    area = 0.5 * np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1])
    assert area == pytest.approx(1.2 * 0.6)  # positive: counter-clockwise


def test_inflated_polygon_holds_every_point_within_the_radius():
    grown = inflate_polygon(BOX, 0.3)
    rng = np.random.default_rng(1)
    # points at distance < 0.3 from the box (sampled around its boundary) are all inside
    edge = point_at(np.vstack([BOX, BOX[:1]]), rng.uniform(0, 3.6, 2000))
    angle = rng.uniform(0, 2 * np.pi, 2000)
    near = edge + rng.uniform(0, 0.299, (2000, 1)) * np.stack([np.cos(angle), np.sin(angle)], -1)
    assert inside_polygon(near, grown).all()
    # and it is no bigger than the circumscribed 16-gon allows
    assert not inside_polygon(np.array([[0.0, 0.3 + 0.3 / np.cos(np.pi / 16) + 1e-3]]), grown).any()


def test_segment_enters_only_through_the_interior():
    assert segment_enters_polygon([-1, 0], [1, 0], BOX)
    assert not segment_enters_polygon([-1, 0.3], [1, 0.3], BOX)  # along an edge
    assert not segment_enters_polygon([-1, 1], [1, 1], BOX)
    assert not segment_enters_polygon([0.6, -1], [0.6, 1], BOX)
    assert segment_enters_polygon([0.0, 0.0], [0.0, 2.0], BOX)  # from inside


def test_shortest_path_goes_round_the_short_side_and_is_shortest():
    path = shortest_path(np.array([0.0, -1.0]), np.array([0.0, 1.0]), [BOX])
    np.testing.assert_allclose(path[0], [0, -1]), np.testing.assert_allclose(path[-1], [0, 1])
    for a, b in itertools.pairwise(path):
        assert not segment_enters_polygon(a, b, BOX)
    # by hand: round a short side, over two corners: 2·|(0.6, 0.7)| + 0.6
    assert path_length(path) == pytest.approx(2 * np.hypot(0.6, 0.7) + 0.6)
    free = shortest_path(np.array([2.0, 0.0]), np.array([3.0, 1.0]), [BOX])
    assert len(free) == 2 and path_length(free) == pytest.approx(np.sqrt(2))


def test_walled_in_goal_is_refused():
    wall = [
        np.array([[-3, -3], [3, -3], [3, -2.5], [-3, -2.5]]),
        np.array([[-3, 2.5], [3, 2.5], [3, 3], [-3, 3]]),
        np.array([[-3, -3], [-2.5, -3], [-2.5, 3], [-3, 3]]),
        np.array([[2.5, -3], [3, -3], [3, 3], [2.5, 3]]),
    ]
    with pytest.raises(ValueError, match="no walking path"):
        shortest_path(np.array([5.0, 5.0]), np.array([0.0, 0.0]), wall)  # the goal is inside the walls


def test_rounded_corners_keep_the_ends_and_cut_the_corner():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    round_ = round_corners(path, radius=0.3)
    np.testing.assert_allclose(round_[0], path[0]), np.testing.assert_allclose(round_[-1], path[-1])
    assert path_length(round_) < path_length(path)
    assert np.linalg.norm(round_ - [1.0, 0.0], axis=-1).min() > 0.05  # the corner itself is cut


def test_points_and_tangents_by_arc_length():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    np.testing.assert_allclose(point_at(path, np.array([0.0, 1.0, 2.5, 9.0])), [[0, 0], [1, 0], [2, 0.5], [2, 1]])
    np.testing.assert_allclose(tangent_at(path, np.array([1.0, 2.5])), [[1, 0], [0, 1]], atol=1e-12)
