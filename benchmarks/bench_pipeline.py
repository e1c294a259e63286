"""Latency and throughput of ``GraspPipeline.generate``, stage by stage, at the reference sizes.

For one object (a mug, 2048 points) and a standing start 1 m away, untrained reference-size
stages (GraspPoseVAE, TemporalInfilling, LiftUp defaults), ``torch.no_grad()``:

- latency of one call for K = 1 and throughput for K = 64 (``--throughput-k``), each split into
  its steps, timed the way ``generate`` runs them: grasp sampling (``oversample × K`` grasps),
  placement + ranking, marker→joint regression, infilling, lifting + end blend, plausibility
  checks — and the steps only the default body path has: the start pose's body
  (``person``), the grasp refinement of the ``oversample × K`` drawn grasps (``refine``) and the
  body motion with its footsteps (``compose``);
- the whole ``generate`` on the body path (the default) next to the marker path
  (``body="markers"``, the baseline) in the same process: the ratio is the price of one body
  with planted feet and refined grasps; and ``oversample = 4`` next to ``oversample = 1`` on
  the marker path (the price of ranking).

The step costs of the body path do not depend on the weights (a fixed number of refinement
steps, closed-form poses), so untrained stages time it as a trained bundle runs.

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
from graspgen.refine import compose_motion, refine_grasps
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
    lifted = pipe.liftup.lift(joints)
    markers_t = blend_into(lifted, grasp, pipe.blend_frames)
    person, _ = pipe._person(start, None)

    def refine():
        return refine_grasps(
            pipe.procedural, markers, pipe.marker_to_joints(markers), out.marker_contact.reshape(drawn, -1),
            obj.points, obj.normals, person.betas.expand(drawn, -1), pipe.grasp_refinement,
        )  # fmt: skip

    refined = refine()
    end = type(person)(*(x[:k] for x in (refined.pose.angles, refined.pose.transl, refined.pose.betas)))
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
        "person": best_time(lambda: pipe._person(start, None), repeats, device),
        "refine": best_time(refine, repeats, device),
        "compose": best_time(
            lambda: compose_motion(pipe.procedural, joints, person, end, markers=lifted, gait=reference.gait),
            repeats,
            device,
        ),
    }


MARKER_STEPS = ("sample", "place+rank", "regress", "infill", "lift+blend", "checks")
BODY_STEPS = ("sample", "person", "refine", "place+rank", "infill", "lift+blend", "compose", "checks")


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

            def g():
                return torch.Generator(device=dev).manual_seed(0)

            def run(k=k, oversample=4, body="procedural"):
                return pipe.generate(
                    obj, start, num_samples=k, oversample=oversample, generator=g(), warn=False, body=body
                )

            body = best_time(run, args.repeats, dev)
            markers = best_time(lambda: run(body="markers"), args.repeats, dev)
            single = best_time(lambda: run(oversample=1, body="markers"), args.repeats, dev)
            for name, keys, whole in (("body path", BODY_STEPS, body), ("marker path", MARKER_STEPS, markers)):
                total = sum(t[key] for key in keys)
                parts = ", ".join(f"{key} {t[key] * 1e3:.1f} ms" for key in keys)
                print(f"K={k:<3d} {name} steps: {parts}")
                print(
                    f"K={k:<3d} {name} generate: {whole * 1e3:9.1f} ms = {k / whole:7.2f} motions/s "
                    f"(sum of steps {total * 1e3:.1f} ms, ratio {whole / total:.2f})"
                )
            print(
                f"K={k:<3d} body path / marker path: {body / markers:.2f}x; marker path with oversample 1: "
                f"{single * 1e3:.1f} ms, ranking costs {markers / single:.2f}x"
            )
        lift_frames = args.throughput_k * 61
        t_lift = best_time(
            lambda: pipe.liftup.lift(torch.zeros(args.throughput_k, 61, 22, 3, device=dev) + start), args.repeats, dev
        )
        print(f"LiftUp alone: {lift_frames / t_lift:.0f} frames/s at K={args.throughput_k}")


if __name__ == "__main__":
    main()
