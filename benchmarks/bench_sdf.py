"""MeshSDF vs trimesh.proximity.signed_distance: 10,000 points within 5 cm of a ~5,000-face mesh.

Both run in this process, one after the other, on one CPU thread (trimesh is single-threaded).
Build time is reported separately. Run: `.venv/bin/python benchmarks/bench_sdf.py`.
"""

from __future__ import annotations

import time

import numpy as np
import torch
import trimesh

from graspgen.geometry.sdf import MeshSDF


def near_surface_points(mesh: trimesh.Trimesh, n: int, band: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return points + rng.uniform(-band, band, (n, 1)) * mesh.face_normals[face]


def timed(fn, *args, repeats: int = 1, **kwargs) -> tuple[float, object]:
    """Best of ``repeats`` calls (the measured path and the baseline are timed alike)."""
    best, out = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn(*args, **kwargs)
        best = min(best, time.perf_counter() - start)
    return best, out


def main() -> None:
    import argparse

    parser = argparse.ArgumentParser(description="MeshSDF vs trimesh signed distance")
    parser.add_argument(
        "--repeats", type=int, default=2, help="best of N for both (trimesh on the dense mesh: ~20-60 s a call)"
    )
    repeats = parser.parse_args().repeats
    torch.set_num_threads(1)
    from graspgen.synthetic.objects import make_object

    meshes = {
        "icosphere r=8cm": trimesh.creation.icosphere(subdivisions=4, radius=0.08),
        "torus R=6cm r=2cm": trimesh.creation.torus(0.06, 0.02, major_sections=64, minor_sections=40),
        "capsule r=3cm h=10cm": trimesh.creation.capsule(0.1, 0.03),
        "box 10x20x5 cm": trimesh.creation.box((0.1, 0.2, 0.05)),
        "synthetic mug (marching tetrahedra)": make_object("mug", "mug", np.random.default_rng(0)).mesh(),
    }
    print(
        f"torch {torch.__version__}, trimesh {trimesh.__version__}, threads={torch.get_num_threads()}, "
        f"best of {repeats} for both"
    )
    print("10,000 points within 5 cm of the surface (surface samples moved along the normal by U(-5, 5) cm)")
    print("| mesh | faces | build (s) | MeshSDF query (s) | trimesh (s) | speed-up | max abs error (m) |")
    print("|---|---|---|---|---|---|---|")
    for name, mesh in meshes.items():
        points = near_surface_points(mesh, 10_000, band=0.05)
        query = torch.tensor(points, dtype=torch.float32)
        build, sdf = timed(MeshSDF.from_trimesh, mesh)
        sdf(query[:100])  # warm-up, both
        trimesh.proximity.signed_distance(mesh, points[:100])
        ours_s, ours = timed(sdf, query, repeats=repeats)
        ref_s, ref = timed(trimesh.proximity.signed_distance, mesh, points, repeats=repeats)
        err = float(np.abs(ours.numpy() + ref).max())  # trimesh is positive inside
        print(
            f"| {name} | {len(mesh.faces)} | {build:.2f} | {ours_s:.3f} | {ref_s:.2f} "
            f"| {ref_s / ours_s:.1f}x | {err:.1e} |"
        )


if __name__ == "__main__":
    main()
