"""Latency and throughput of ``GraspPipeline.generate``, stage by stage, at the reference sizes.

For one object (a mug, 2048 points) and a standing start 1 m away, untrained reference-size
stages (GraspPoseVAE, TemporalInfilling, LiftUp defaults), ``torch.no_grad()``:

- latency of one call for K = 1 and throughput for K = 64, each split into its steps — grasp
  sampling (``oversample × K`` grasps), placement + ranking, marker→joint regression,
  infilling, lifting + end blend, plausibility checks — timed the way ``generate`` runs them;
- the whole ``generate`` next to the sum of its steps, and ``oversample = 4`` (the default,
  ranking) next to ``oversample = 1`` (no ranking): the ratio is the price of ranking.

Run: ``.venv/bin/python benchmarks/bench_pipeline.py [--repeats 3] [--threads 2] [--device cpu]``.
"""

from __future__ import annotations

import argparse
import time

import torch
import trimesh

from graspgen.body.regressor import MarkerToJoints
from graspgen.geometry.frames import approach_frame
from graspgen.metrics.plausibility import BodyReference, check_motion
from graspgen.pipeline import GraspObject, GraspPipeline
from graspgen.pipeline.placement import blend_into, grasp_scores, turn_to_face
from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling


def best_time(fn, repeats: int, device: str) -> float:
    def run():
        fn()
        if device.startswith("cuda"):
            torch.cuda.synchronize()

    run()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def steps(
    pipe: GraspPipeline,
    obj: GraspObject,
    start: torch.Tensor,
    k: int,
    oversample: int,
    reference: BodyReference,
    device: str,
    repeats: int,
) -> dict[str, float]:
    """Best-of times of each step of ``generate`` for K motions, run as ``generate`` runs them."""
    drawn = k * oversample
    points, normals = obj.points[None], obj.normals[None]
    frame = approach_frame(points, start[:, 0])
    local, local_normals = frame.apply(points), normals @ frame.rotation.transpose(1, 2)
    height = points.mean(1)[:, 2]
    g = torch.Generator(device=device).manual_seed(0)
    out = pipe.pose.sample(local, local_normals, height, num_samples=drawn, generator=g)
    markers = frame.invert(out.markers.reshape(1, -1, 3)).reshape(drawn, 143, 3)
    targets = start[:, 0].expand(drawn, -1)

    def rank():
        turned, _ = turn_to_face(markers, pipe.marker_to_joints(markers)[:, 0], obj.centroid, targets)
        score = grasp_scores(turned, pipe.marker_to_joints(turned), obj.points, obj.normals, reference)["score"]
        return turned[score.argsort()[:k]]

    grasp = rank()
    grasp_joints = pipe.marker_to_joints(grasp)
    starts = start.expand(k, -1, -1)
    joints = pipe.infill.infill(starts, grasp_joints)
    markers_t = blend_into(pipe.liftup.lift(joints), grasp, pipe.blend_frames)
    return {
        "sample": best_time(
            lambda: pipe.pose.sample(local, local_normals, height, num_samples=drawn, generator=g), repeats, device
        ),
        "place+rank": best_time(rank, repeats, device),
        "regress": best_time(lambda: pipe.marker_to_joints(grasp), repeats, device),
        "infill": best_time(lambda: pipe.infill.infill(starts, grasp_joints), repeats, device),
        "lift+blend": best_time(
            lambda: blend_into(pipe.liftup.lift(joints), grasp, pipe.blend_frames), repeats, device
        ),
        "checks": best_time(
            lambda: check_motion(joints, markers_t, obj.points, obj.normals, reference), repeats, device
        ),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--throughput-k", type=int, default=64)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    dev = args.device
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, device {dev}, best of {args.repeats}")
    w = torch.rand(22, 143)
    with torch.no_grad():
        pipe = (
            GraspPipeline(GraspPoseVAE(), TemporalInfilling(), LiftUp(), MarkerToJoints(w / w.sum(1, keepdim=True)))
            .eval()
            .to(dev)
        )
        obj = GraspObject.from_mesh(trimesh.creation.cylinder(radius=0.04, height=0.1), position=(0.0, 0.0, 0.8)).to(
            dev
        )
        start, _ = pipe.standing_start(obj.to("cpu"), 1.0, 0.0)
        start = start.to(dev)
        reference = pipe._reference(start[None].cpu(), None)
        pipe.reference = reference
        for k in (1, args.throughput_k):
            t = steps(pipe, obj, start[None], k, 4, reference, dev, args.repeats)
            total = sum(t.values())

            def g():
                return torch.Generator(device=dev).manual_seed(0)

            def run(k=k, oversample=4):
                return pipe.generate(obj, start, num_samples=k, oversample=oversample, generator=g(), warn=False)

            whole = best_time(run, args.repeats, dev)
            single = best_time(lambda: run(oversample=1), args.repeats, dev)
            parts = ", ".join(f"{name} {v * 1e3:.1f} ms" for name, v in t.items())
            print(f"K={k:<3d} steps: {parts}")
            print(
                f"K={k:<3d} generate (oversample 4): {whole * 1e3:9.1f} ms = {k / whole:7.2f} motions/s "
                f"(sum of steps {total * 1e3:.1f} ms, ratio {whole / total:.2f}); "
                f"oversample 1: {single * 1e3:9.1f} ms; "
                f"ranking costs {whole / single:.2f}x (place+rank alone {t['place+rank'] / whole:.1%} of the call)"
            )
        lift_frames = args.throughput_k * 61
        t_lift = best_time(
            lambda: pipe.liftup.lift(torch.zeros(args.throughput_k, 61, 22, 3, device=dev) + start), args.repeats, dev
        )
        print(f"LiftUp alone: {lift_frames / t_lift:.0f} frames/s at K={args.throughput_k}")


if __name__ == "__main__":
    main()
