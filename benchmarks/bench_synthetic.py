"""Build times of the synthetic data, and the procedural body's FK against a naive baseline.

Usage: ``python benchmarks/bench_synthetic.py [--sizes tiny small] [--medium]``.

* Build time of each size in a temp folder, as a ratio to its budget (tiny 30 s, small 120 s,
  medium 1200 s on the 2-core CPU). ``medium`` is only built with ``--medium`` (it takes minutes);
  otherwise its time is estimated from the measured per-unit costs of the small build.
* Forward kinematics + backward of the procedural body at batch 64: the level-batched FK the
  body uses vs a naive joint-by-joint loop (the baseline), run side by side in this process.
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time

import torch

from graspgen.body.procedural import (
    ALL_JOINT_PARENTS,
    NUM_ALL_JOINTS,
    ProceduralBody,
    euler_to_matrix,
)
from graspgen.synthetic import SIZES, build_synthetic

BUDGET_S = {"tiny": 30.0, "small": 120.0, "medium": 1200.0}


def _naive_fk(body: ProceduralBody, angles: torch.Tensor) -> torch.Tensor:
    rot = euler_to_matrix(angles)
    off = body.rest_offsets
    g = [rot[:, 0]]
    p = [torch.zeros(angles.shape[0], 3)]
    for j in range(1, NUM_ALL_JOINTS):
        par = ALL_JOINT_PARENTS[j]
        g.append(g[par] @ rot[:, j])
        p.append(p[par] + g[par] @ off[j])
    joints = torch.stack(p, 1)
    rots = torch.stack(g, 1)
    mb = body.marker_bones
    return joints[:, mb] + (rots[:, mb] @ body.marker_offsets[..., None])[..., 0]


def bench_fk(repeats: int = 30, batch: int = 64) -> dict:
    body = ProceduralBody()
    a = (torch.rand(batch, NUM_ALL_JOINTS, 3) - 0.5).requires_grad_(True)

    def run(fn):
        for _ in range(3):
            fn().sum().backward()
        t = time.perf_counter()
        for _ in range(repeats):
            fn().sum().backward()
        return (time.perf_counter() - t) / repeats

    ours = run(lambda: body.forward_angles(a).markers)
    naive = run(lambda: _naive_fk(body, a))
    return {
        "batch": batch,
        "level_batched_ms": round(1000 * ours, 2),
        "naive_ms": round(1000 * naive, 2),
        "speedup": round(naive / ours, 2),
    }


def bench_build(size: str, seed: int = 0) -> dict:
    root = tempfile.mkdtemp(prefix=f"graspgen-bench-synth-{size}-")
    try:
        t = time.perf_counter()
        stats = build_synthetic(root, size=size, seed=seed, progress=False)
        seconds = time.perf_counter() - t
    finally:
        shutil.rmtree(root, ignore_errors=True)
    g = stats["grasps"]
    return {
        "size": size,
        "seconds": round(seconds, 1),
        "budget_s": BUDGET_S[size],
        "ratio_to_budget": round(seconds / BUDGET_S[size], 3),
        "motion_frames": stats["motions"]["frames"],
        "motion_seconds": stats["motions"]["seconds"],
        "grasp_attempts": g["attempts"],
        "grasps_accepted": g["accepted"],
        "acceptance_rate": g["acceptance_rate"],
        "grasp_seconds": g["seconds"],
        "object_seconds": g["seconds_objects"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", nargs="+", default=["tiny", "small"], choices=list(SIZES))
    parser.add_argument("--medium", action="store_true", help="also build medium (minutes)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(json.dumps({"fk_forward_backward": bench_fk()}))
    results = {}
    sizes = list(dict.fromkeys([*args.sizes, *(["medium"] if args.medium else [])]))
    for size in sizes:
        results[size] = bench_build(size)
        print(json.dumps(results[size]))
    if "medium" not in results and "small" in results:
        s, m = SIZES["small"], SIZES["medium"]
        r = results["small"]
        per_motion = r["motion_seconds"] / s.motions
        per_attempt = (r["grasp_seconds"] - r["object_seconds"]) / (s.grasp_batches * s.attempts_per_batch)
        per_object = r["object_seconds"] / (11 * s.instances_per_kind)
        est = (
            per_motion * m.motions
            + per_attempt * m.grasp_batches * m.attempts_per_batch
            + per_object * 11 * m.instances_per_kind
        )
        print(
            json.dumps(
                {
                    "size": "medium",
                    "estimated_seconds": round(est, 1),
                    "budget_s": BUDGET_S["medium"],
                    "ratio_to_budget": round(est / BUDGET_S["medium"], 3),
                }
            )
        )


if __name__ == "__main__":
    main()
