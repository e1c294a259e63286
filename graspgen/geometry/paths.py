"""Walking paths on the floor: the shortest way around convex obstacles, rounded corners, and
positions along a path by arc length. Pure numpy, ``float64``, 2-D (``x, y`` in metres).

Obstacles are convex polygons (counter-clockwise ``(N, 2)`` vertices), e.g. a table's footprint
grown by the body's radius (:func:`inflate_polygon`). The shortest path between two points that
does not enter any of them runs along the visibility graph of the points and the obstacles'
corners (:func:`shortest_path`).
"""

from __future__ import annotations

import heapq

import numpy as np

__all__ = [
    "convex_hull",
    "convex_hull_indices",
    "inflate_polygon",
    "inside_polygon",
    "segment_enters_polygon",
    "shortest_path",
    "round_corners",
    "path_length",
    "point_at",
    "tangent_at",
]


def convex_hull_indices(points: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of 2-D points ``(N, 2)``, counter-clockwise from the lowest-x
    (then lowest-y) point; collinear points on the hull are left out (monotone chain)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    order = np.lexsort((p[:, 1], p[:, 0]))

    def cross(o, a, b):
        return (p[a, 0] - p[o, 0]) * (p[b, 1] - p[o, 1]) - (p[a, 1] - p[o, 1]) * (p[b, 0] - p[o, 0])

    def chain(indices) -> list[int]:
        out: list[int] = []
        for i in indices:
            while len(out) >= 2 and cross(out[-2], out[-1], i) <= 0:
                out.pop()
            out.append(int(i))
        return out

    if len(p) < 3:
        return order
    lower, upper = chain(order), chain(order[::-1])
    return np.array(lower[:-1] + upper[:-1], dtype=np.int64)


def convex_hull(points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` points → the corners ``(H, 2)`` of their convex hull, counter-clockwise from the
    lowest-x (then lowest-y) point; fewer than 3 when the points are collinear or too few."""
    p = np.unique(np.asarray(points, dtype=np.float64).reshape(-1, 2), axis=0)
    if len(p) < 3:
        return p
    return p[convex_hull_indices(p)]


def inflate_polygon(polygon: np.ndarray, radius: float, segments: int = 16) -> np.ndarray:
    """A convex polygon ``(N, 2)`` grown by ``radius`` metres: the convex hull of its corners
    moved by a regular ``segments``-gon that circumscribes the circle of that radius, so that it
    contains every point within ``radius`` of the polygon (counter-clockwise ``(M, 2)``)."""
    poly = convex_hull(polygon)
    if radius <= 0:
        return poly
    a = 2 * np.pi * (np.arange(segments) + 0.5) / segments
    ring = radius / np.cos(np.pi / segments) * np.stack([np.cos(a), np.sin(a)], axis=-1)
    return convex_hull((poly[:, None, :] + ring[None]).reshape(-1, 2))


def _outward(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The outward unit normal of the counter-clockwise edge ``a → b``."""
    d = b - a
    n = np.array([d[1], -d[0]])
    return n / max(np.linalg.norm(n), 1e-12)


def inside_polygon(points: np.ndarray, polygon: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """``(..., 2)`` points → ``(...)`` bool: strictly inside the convex counter-clockwise
    ``polygon`` by more than ``margin`` metres."""
    p = np.asarray(points, dtype=np.float64)
    poly = np.asarray(polygon, dtype=np.float64)
    a, b = poly, np.roll(poly, -1, axis=0)
    d = b - a
    length = np.linalg.norm(d, axis=-1)
    # signed distance to each edge's line, positive inside for a counter-clockwise polygon
    rel = p[..., None, :] - a
    side = (d[:, 0] * rel[..., 1] - d[:, 1] * rel[..., 0]) / np.maximum(length, 1e-12)
    return (side > margin).all(axis=-1)


def segment_enters_polygon(a: np.ndarray, b: np.ndarray, polygon: np.ndarray, tol: float = 1e-7) -> bool:
    """Whether the segment ``a → b`` passes through the interior of a convex polygon (touching
    its boundary or running along an edge does not count) — Cyrus–Beck clipping."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    poly = np.asarray(polygon, np.float64)
    t0, t1 = 0.0, 1.0
    d = b - a
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        n = _outward(p, q)
        num = float(np.dot(n, a - p))  # > 0: a is outside this edge
        den = float(np.dot(n, d))
        if abs(den) < 1e-12:
            if num > -tol:
                return False  # parallel to the edge, on or outside it
            continue
        t = -num / den
        if den < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    if t1 - t0 <= 1e-9:
        return False
    mid = a + 0.5 * (t0 + t1) * d
    return bool(inside_polygon(mid, poly, margin=tol))


def shortest_path(start: np.ndarray, goal: np.ndarray, obstacles: list[np.ndarray]) -> np.ndarray:
    """The shortest polyline ``(N, 2)`` from ``start`` to ``goal`` that does not pass through the
    interior of any convex obstacle (Dijkstra over the visibility graph of the two points and
    the obstacles' corners). The first row is ``start`` and the last ``goal``.

    An end that lies inside an obstacle is allowed to leave (enter) it straight: segments from
    (to) it are not checked against the obstacles that contain it.

    Raises:
        ValueError: no path exists (the goal is walled in).
    """
    start, goal = np.asarray(start, np.float64), np.asarray(goal, np.float64)
    polys = [convex_hull(o) for o in obstacles if len(o) >= 3]
    nodes = [start, goal] + [v for poly in polys for v in poly]
    owner = [-1, -1] + [i for i, poly in enumerate(polys) for _ in poly]
    skip = {0: {i for i, p in enumerate(polys) if inside_polygon(start, p)},
            1: {i for i, p in enumerate(polys) if inside_polygon(goal, p)}}  # fmt: skip
    n = len(nodes)

    def visible(i: int, j: int) -> bool:
        for k, poly in enumerate(polys):
            if k in skip.get(i, ()) or k in skip.get(j, ()):
                continue
            if owner[i] == owner[j] == k:
                # two corners of one convex polygon see each other only along its boundary
                m = len(poly)
                ii, jj = i - owner.index(k), j - owner.index(k)
                if (ii - jj) % m in (1, m - 1):
                    continue
                return False
            if segment_enters_polygon(nodes[i], nodes[j], poly):
                return False
        return True

    dist = np.full(n, np.inf)
    prev = np.full(n, -1)
    dist[0] = 0.0
    queue = [(0.0, 0)]
    done = np.zeros(n, bool)
    while queue:
        d, i = heapq.heappop(queue)
        if done[i]:
            continue
        done[i] = True
        if i == 1:
            break
        for j in range(n):
            if done[j] or j == i or not visible(i, j):
                continue
            nd = d + float(np.linalg.norm(nodes[j] - nodes[i]))
            if nd < dist[j] - 1e-12:
                dist[j], prev[j] = nd, i
                heapq.heappush(queue, (nd, j))
    if not np.isfinite(dist[1]):
        raise ValueError(
            f"no walking path from {start.round(3).tolist()} to {goal.round(3).tolist()} around the obstacles"
        )
    path, i = [], 1
    while i != -1:
        path.append(nodes[i])
        i = prev[i]
    return np.array(path[::-1])


def round_corners(path: np.ndarray, radius: float = 0.3, samples: int = 8) -> np.ndarray:
    """Replace each inner corner of a polyline ``(N, 2)`` by a quadratic Bézier arc that starts
    and ends ``radius`` metres (at most half of each adjacent segment) before and after the
    corner, so that a body walking it turns smoothly. The ends are kept."""
    path = np.asarray(path, np.float64)
    if len(path) < 3 or radius <= 0:
        return path
    out = [path[0]]
    for i in range(1, len(path) - 1):
        a, c, b = path[i - 1], path[i], path[i + 1]
        la, lb = np.linalg.norm(c - a), np.linalg.norm(b - c)
        r = min(radius, 0.5 * la, 0.5 * lb)
        if r < 1e-9:
            out.append(c)
            continue
        p0 = c + (a - c) * (r / la)
        p2 = c + (b - c) * (r / lb)
        u = np.linspace(0.0, 1.0, samples)[:, None]
        out.extend((1 - u) ** 2 * p0 + 2 * u * (1 - u) * c + u**2 * p2)
    out.append(path[-1])
    pts = np.array(out)
    keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=-1) > 1e-9]
    return pts[keep]


def path_length(path: np.ndarray) -> float:
    """The length of a polyline ``(N, 2)`` in metres."""
    return float(np.linalg.norm(np.diff(np.asarray(path, np.float64), axis=0), axis=-1).sum())


def _arc(path: np.ndarray) -> np.ndarray:
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=-1))]


def point_at(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points ``(..., 2)`` at arc lengths ``s (...)`` along a polyline ``(N, 2)`` (clamped to it)."""
    path = np.asarray(path, np.float64)
    arc = _arc(path)
    s = np.clip(np.asarray(s, np.float64), 0.0, arc[-1])
    return np.stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])], axis=-1)


def tangent_at(path: np.ndarray, s: np.ndarray, window: float = 0.05) -> np.ndarray:
    """Unit tangents ``(..., 2)`` of a polyline at arc lengths ``s`` (central difference over
    ``window`` metres, one-sided at the ends)."""
    path = np.asarray(path, np.float64)
    total = _arc(path)[-1]
    s = np.asarray(s, np.float64)
    lo = np.clip(s - window, 0.0, total)
    hi = np.clip(s + window, 0.0, total)
    d = point_at(path, hi) - point_at(path, lo)
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    fallback = path[-1] - path[0]
    fallback = fallback / max(np.linalg.norm(fallback), 1e-12)
    return np.where(norm > 1e-12, d / np.maximum(norm, 1e-12), fallback)
