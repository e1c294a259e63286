"""Throughput of the stages' public methods on CPU at the reference sizes (untrained weights).

Each measurement runs next to a baseline in the same process and prints the ratio:

- ``GraspPoseVAE.sample``: K grasps in one call vs K calls of one grasp (the object is encoded
  once per call, so one call amortises it);
- ``TemporalInfilling.infill``: the refined motion vs the plain linear interpolation it starts
  from (the cost of the learned refinement);
- ``LiftUp.lift``: world-in / world-out lifting (per-frame canonicalisation + restore) vs the bare
  backbone on already-canonical frames (the cost of the frame handling).

Run: ``.venv/bin/python benchmarks/bench_stages.py [--repeats 3] [--threads 2]``.
"""

from __future__ import annotations

import argparse
import time

import torch

from graspgen.geometry.frames import canonicalize_motion
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling


def best_time(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def standing(batch: int) -> torch.Tensor:
    joints = torch.randn(batch, 22, 3) * 0.15 + torch.tensor([0.0, 0.0, 0.9])
    joints[:, 1], joints[:, 2] = torch.tensor([-0.1, 0.0, 0.9]), torch.tensor([0.1, 0.0, 0.9])
    return joints + torch.randn(batch, 1, 3) * torch.tensor([1.0, 1.0, 0.0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--samples", type=int, default=8, help="K grasps per object")
    parser.add_argument("--batch", type=int, default=8, help="motions per infill / lift call")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, best of {args.repeats}")

    with torch.no_grad():
        vae = GraspPoseVAE().eval()
        normals = torch.nn.functional.normalize(torch.randn(1, 2048, 3), dim=-1)
        points, height = normals * 0.05, torch.tensor([0.9])
        k = args.samples
        g = torch.Generator().manual_seed(0)
        joint = best_time(lambda: vae.sample(points, normals, height, k, generator=g), args.repeats)
        separate = best_time(
            lambda: [vae.sample(points, normals, height, 1, generator=g) for _ in range(k)], args.repeats
        )
        print(
            f"GraspPoseVAE.sample  K={k} in one call: {joint * 1e3:8.1f} ms ({k / joint:7.1f} grasps/s); "
            f"{k} calls of K=1: {separate * 1e3:8.1f} ms; ratio {separate / joint:5.2f}x"
        )

        infill = TemporalInfilling().eval()
        start, end = standing(args.batch), standing(args.batch)
        refined = best_time(lambda: infill.infill(start, end), args.repeats)
        linear = best_time(lambda: linear_interpolation(start, end, 61), args.repeats)
        print(
            f"TemporalInfilling.infill B={args.batch}: {refined * 1e3:8.1f} ms "
            f"({args.batch / refined:7.1f} motions/s); "
            f"linear interpolation: {linear * 1e3:8.3f} ms; refinement costs {refined / linear:8.0f}x"
        )

        liftup = LiftUp().eval()
        motion = linear_interpolation(start, end, 61)  # (B, 61, 22, 3)
        frames = args.batch * 61
        canonical = canonicalize_motion(motion.reshape(-1, 1, 22, 3))[0][:, 0]
        world = best_time(lambda: liftup.lift(motion), args.repeats)
        bare = best_time(lambda: liftup.backbone(canonical), args.repeats)
        print(
            f"LiftUp.lift B={args.batch}xT=61: {world * 1e3:8.1f} ms ({frames / world:8.0f} frames/s); "
            f"bare backbone: {bare * 1e3:8.1f} ms; frame handling overhead {world / bare:5.2f}x"
        )


if __name__ == "__main__":
    main()
