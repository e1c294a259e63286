"""Body fitting speed and accuracy, with baselines run side by side in this process.

1. GridSDF vs ``trimesh.proximity.signed_distance`` (and the exact MeshSDF) on 10,000 points within
   2 cm of a mesh: query time, speed-up, max error within 2 cm, build time.
2. ``fit_smplx`` on 61 frames (30 fps) of a known smooth motion of the random SMPL-X test model
   (built in a temp dir exactly as the test fixture does): the default schedule against the
   baseline "plain Adam, 300 steps" loop on the same marker-only forward.

Run: ``.venv/bin/python benchmarks/bench_fitting.py`` (add ``--quick`` for a 16-frame fit).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def near_surface(mesh: trimesh.Trimesh, n: int, band: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    points, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return points + rng.uniform(-band, band, (n, 1)) * mesh.face_normals[face]


def bench_grid() -> None:
    from graspgen.geometry.grid_sdf import GridSDF
    from graspgen.geometry.sdf import MeshSDF
    from graspgen.synthetic.objects import make_object

    meshes = {
        "icosphere r=5cm": trimesh.creation.icosphere(subdivisions=4, radius=0.05),
        "box 8x6x4 cm": trimesh.creation.box((0.08, 0.06, 0.04)),
        "synthetic mug": make_object("mug", "mug", np.random.default_rng(0)).mesh(),
    }
    print("## GridSDF vs trimesh.proximity.signed_distance (10,000 points within 2 cm, 1 thread)")
    print(
        "| mesh | faces | grid | build (s) | GridSDF (ms) | MeshSDF (ms) | trimesh (ms) | vs trimesh | vs MeshSDF "
        "| max err ≤2 cm (mm) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, mesh in meshes.items():
        t0 = time.perf_counter()
        grid = GridSDF.from_mesh(mesh)
        build = time.perf_counter() - t0
        pts = near_surface(mesh, 10_000, 0.02)
        q = torch.tensor(pts, dtype=torch.float32)
        exact = MeshSDF.from_trimesh(mesh)
        # all three alike: one warm-up call on 100 points, then the best of 3 full calls
        t_grid, d = best_of(grid, q)
        t_exact, ref = best_of(exact, q)
        t_tri, _ = best_of(lambda p, m=mesh: trimesh.proximity.signed_distance(m, p), pts)
        near = ref.abs() <= 0.02
        err = float((d - ref)[near].abs().max()) * 1000
        print(
            f"| {name} | {len(mesh.faces)} | {tuple(grid.values.shape)} @ {grid.spacing * 1000:.1f} mm | {build:.2f} "
            f"| {t_grid * 1000:.2f} | {t_exact * 1000:.0f} | {t_tri * 1000:.0f} | {t_tri / t_grid:.0f}× "
            f"| {t_exact / t_grid:.0f}× | {err:.3f} |"
        )


def best_of(fn, x, repeats: int = 3):
    """``(best seconds, result)`` of ``repeats`` calls ``fn(x)`` after a warm-up on ``x[:100]``."""
    fn(x[:100])
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(x)
        best = min(best, time.perf_counter() - t0)
    return best, out


def adam_baseline(model, markers: torch.Tensor, steps: int = 300) -> torch.Tensor:
    """The plain loop: Adam (lr 0.01) on all parameters from zero pose (centroid translation), markers only."""
    t = markers.shape[0]
    p = {
        n: torch.zeros(t, d, requires_grad=True)
        for n, d in (
            ("global_orient", 3),
            ("body_pose", 63),
            ("left_hand_pose", 45),
            ("right_hand_pose", 45),
            ("jaw_pose", 3),
        )
    }
    with torch.no_grad():  # translation start: marker centroid minus the rest pose's
        rest = model(global_orient=torch.zeros(1, 3), body_pose=torch.zeros(1, 63)).markers.mean(1)
    p["transl"] = (markers.mean(1) - rest).clone().requires_grad_(True)
    betas = torch.zeros(10, requires_grad=True)
    opt = torch.optim.Adam([*p.values(), betas], lr=0.01)
    for _ in range(steps):
        opt.zero_grad()
        out = model(betas=betas, **p)
        loss = (out.markers - markers).square().sum(-1).mean()
        loss.backward()
        opt.step()
    with torch.no_grad():
        return (model(betas=betas, **p).markers - markers).norm(dim=-1)


def bench_fit(frames: int) -> None:
    from graspgen.fitting import fit_smplx
    from tests.fitting.truth import marker_model, true_motion
    from tests.fixtures.smplx_model import write_test_smplx_model

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        for i, (gender, columns) in enumerate((("NEUTRAL", 400), ("MALE", 20), ("FEMALE", 20))):
            write_test_smplx_model(root / "smplx" / f"SMPLX_{gender}.npz", seed=i, num_shape_columns=columns)
        _, markers, joints = true_motion(str(root), t=frames, seed=1)
        print(f"\n## fit_smplx, {frames} frames of a known motion, random SMPL-X test model, torch threads = 1")
        print("| method | time (s) | mean marker err (cm) | worst marker (cm) | mean joint err (cm) |")
        print("|---|---|---|---|---|")
        model = marker_model(str(root))
        for b in model.buffers():
            b.requires_grad_(False)
        t0 = time.perf_counter()
        err = adam_baseline(model, markers)
        t_adam = time.perf_counter() - t0
        print(
            f"| baseline: Adam 300 steps, markers only | {t_adam:.1f} | {float(err.mean()) * 100:.2f} "
            f"| {float(err.max()) * 100:.2f} | – |"
        )
        t0 = time.perf_counter()
        fit = fit_smplx(markers, str(root))
        t_fit = time.perf_counter() - t0
        je = (fit.joints[0] - joints).norm(dim=-1)
        err = (fit.markers[0] - markers).norm(dim=-1)
        print(
            f"| fit_smplx (rigid start, body, all; L-BFGS) | {t_fit:.1f} | {float(err.mean()) * 100:.2f} "
            f"| {float(err.max()) * 100:.2f} | {float(je.mean()) * 100:.2f} |"
        )
        print(f"time ratio fit_smplx / Adam baseline: {t_fit / t_adam:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="16 frames instead of 61")
    parser.add_argument("--skip-grid", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, trimesh {trimesh.__version__}")
    if not args.skip_grid:
        bench_grid()
    bench_fit(16 if args.quick else 61)


if __name__ == "__main__":
    main()
