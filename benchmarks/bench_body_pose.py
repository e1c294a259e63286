"""The closed-form pose of the procedural body (``fit_betas`` + ``solve_pose``) against the
iterative fit (``fit_procedural``, the baseline), on the synthetic data's own motions.

Motions: one sequence of every synthetic motion kind (walk, reach, bend, squat, gesture, idle;
``graspgen.synthetic.motions``, seeded), cut to 61 frames, made by the procedural body with a
random shape — so the exact answer is known. Both paths get the same recorded markers; the
closed form also the recorded joints, as the motion refinement has them (``fit_procedural``
takes markers only, so it solves the harder problem: the ratio is the price of what each path
is used for, not of the same problem); the shape of the closed form comes from frame 0's
joints. Reported per path: wall time (best of ``--repeats``, warm-up first, one thread each),
mean and worst marker error, mean joint error; and the speed-up.

Run: ``.venv/bin/python benchmarks/bench_body_pose.py [--repeats 3]`` (≈ 1 min).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.fitting import fit_betas, fit_procedural, solve_pose
from graspgen.synthetic.motions import MOTION_KINDS, generate_motion


def best_time(fn, repeats: int) -> tuple[float, object]:
    out = fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=61)
    args = parser.parse_args()
    torch.set_num_threads(1)
    body = ProceduralBody()
    rng = np.random.default_rng(0)
    print(f"torch {torch.__version__}, 1 thread, best of {args.repeats}; {args.frames} frames per motion")
    print(f"{'kind':>8} {'path':>12} {'time (s)':>9} {'markers mean / worst (cm)':>26} {'joints mean (cm)':>17}")
    ratios = []
    for kind in MOTION_KINDS:
        sample = generate_motion(body, kind, rng, rng.normal(0, 1, 4))
        joints = torch.from_numpy(sample.joints[: args.frames]).float()
        markers = torch.from_numpy(sample.markers[: args.frames]).float()

        def closed_form(joints=joints, markers=markers):
            betas = fit_betas(joints[:1], body)[0]
            return solve_pose(body, betas, joints, markers).forward(body)

        fast, out = best_time(closed_form, args.repeats)
        slow, fit = best_time(lambda markers=markers: fit_procedural(markers), 1)  # slow: one timed run
        for name, seconds, m, j in (
            ("closed form", fast, out.markers, out.joints),
            ("fit_procedural", slow, fit.markers[0], fit.joints[0]),
        ):
            e = (m - markers).norm(dim=-1)
            ej = (j - joints).norm(dim=-1)
            print(
                f"{kind:>8} {name:>12} {seconds:9.3f} {e.mean() * 100:12.2f} / {e.max() * 100:5.2f}"
                f" {ej.mean() * 100:17.2f}"
            )
        ratios.append(slow / fast)
    print(f"closed form is {min(ratios):.0f}–{max(ratios):.0f}× faster than fit_procedural")


if __name__ == "__main__":
    main()
