"""``graspgen demo`` (``make demo``): the shipped default model end to end, without training.

1. **objects the model never saw** — one of each synthetic kind, drawn from a random stream the
   training data never uses (:data:`DEMO_OBJECT_SEED`), written to ``out/objects/*.ply``, and a
   can (r = 3.5 cm, h = 14 cm), each on a 0.8 m table (the can's a fixed 1.2 × 0.6 m box);
2. **generate** K motions towards each object from a standing start 1 m away (the can from four
   sides, from 2.5 m and 5 m, and with the left hand) with :meth:`graspgen.GraspPipeline.default`;
3. **render** a strip and a grasp sheet per scene (``out/<scene>_motion.png``,
   ``out/<scene>_grasps.png``; an MP4 of the first) and keep each motion (``out/<scene>.npz``);
   the can from its first side also as an offline browser viewer (``out/can_000deg.html``) and an
   animated glTF file (``out/can_000deg.glb``);
4. **evaluate** every motion with the plausibility checks — hand on the object, not in it, feet
   on the floor, heels that do not skate, bones that keep their length — in
   ``out/results.md`` (and ``out/summary.json``), beside the shipped model's own evaluation on
   the synthetic test split (its manifest; docs/default-model.md).

``graspgen demo-train`` is the demo that trains the stages first.
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

__all__ = ["DEMO_OBJECT_SEED", "DEMO_KINDS", "add_arguments", "run", "run_demo"]

# The synthetic builder seeds object i of kind k with default_rng([seed, 2, k, i]); a stream of
# another length never coincides with one of those.
DEMO_OBJECT_SEED = (20261222, 7)
DEMO_KINDS = ("mug", "bottle", "bowl", "box", "wineglass", "camera")
SIDES = (0.0, 90.0, 180.0, 270.0)
FAR_STARTS = ((2.5, 45.0), (5.0, 200.0))  # (distance m, angle deg) of the can's far starts
TABLE = 0.8  # m: the height every object stands at
VIEWER_SCENE = "can_000deg"  # the README's picture: also as an offline viewer (.html) and an animation (.glb)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="demo_out", help="output folder (default demo_out)")
    parser.add_argument("--num-samples", "-k", type=int, default=4, metavar="K", help="motions per scene (default 4)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoints", default=None, metavar="DIR", help="a bundle instead of the shipped model")
    parser.add_argument("--kinds", default=",".join(DEMO_KINDS), help="synthetic object kinds, comma-separated")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4 of the first scene")


def run(args: argparse.Namespace) -> int:
    kinds = tuple(k for k in args.kinds.split(",") if k)
    run_demo(args.out, num_samples=args.num_samples, seed=args.seed, checkpoints=args.checkpoints, kinds=kinds,
             video=not args.no_video)  # fmt: skip
    return 0


def demo_objects(out: Path, kinds: tuple[str, ...] = DEMO_KINDS) -> list[Path]:
    """Write one unseen synthetic object per kind to ``out/objects/<kind>_demo.ply`` (floor at z = 0)."""
    import numpy as np

    from graspgen._files import atomic_path
    from graspgen.synthetic.objects import OBJECT_KINDS, make_object

    unknown = [k for k in kinds if k not in OBJECT_KINDS]
    if unknown:
        raise ValueError(f"--kinds: unknown object kinds {unknown}; known: {list(OBJECT_KINDS)}")
    paths = []
    for kind in kinds:
        path = out / "objects" / f"{kind}_demo.ply"
        if not path.is_file():
            rng = np.random.default_rng([*DEMO_OBJECT_SEED, OBJECT_KINDS.index(kind)])
            mesh = make_object(kind, f"{kind}_demo", rng).mesh()
            path.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(path) as tmp:
                mesh.export(tmp, file_type="ply")
        paths.append(path)
    return paths


def _scene_row(scene: str, motion) -> dict:
    reports = motion.metadata["plausibility"]
    steps = motion.metadata.get("steps") or []
    k = len(reports)
    return {
        "scene": scene,
        "samples": k,
        "failing": sum(bool(r["failed"]) for r in reports),
        "failed_checks": sorted({c for r in reports for c in r["failed"]}),
        "final_hand_distance_cm": 100 * sum(r["final_hand_distance"] for r in reports) / k,
        "hand_depth_cm_max": 100 * max(r["hand_depth"] for r in reports),
        "heel_skating": sum(r["heel_skating"] for r in reports) / k,
        "lowest_foot_cm": 100 * min(min(r["foot_height_start"], r["foot_height_end"]) for r in reports),
        "bone_length_error_pct_max": 100 * max(r["bone_length_error"] for r in reports),
        "steps_per_motion": sum(len(s["swings"]) for s in steps) / k if steps else None,
        "hand": motion.metadata.get("hand", "right"),
        "frames": motion.num_frames,
        "support_markers_inside_max": max((r.get("support_markers_inside", 0) for r in reports), default=0),
    }


def _table(rows: list[dict]) -> str:
    head = ("| scene | hand | frames | K | failing | final hand–object (cm) | deepest hand marker (cm) | "
            "markers in the table | heel skating | lowest foot marker (cm) | worst bone error (%) | "
            "steps / motion |")  # fmt: skip
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        steps = f"{r['steps_per_motion']:.2f}" if r["steps_per_motion"] is not None else "—"
        failing = f"{r['failing']}" + (f" ({', '.join(r['failed_checks'])})" if r["failed_checks"] else "")
        lines.append(
            f"| {r['scene']} | {r['hand']} | {r['frames']} | {r['samples']} | {failing} | "
            f"{r['final_hand_distance_cm']:.2f} | {r['hand_depth_cm_max']:.2f} | {r['support_markers_inside_max']} | "
            f"{r['heel_skating']:.3f} | {r['lowest_foot_cm']:.1f} | "
            f"{r['bone_length_error_pct_max']:.1f} | {steps} |"
        )
    return "\n".join(lines)


def run_demo(
    out: str = "demo_out",
    num_samples: int = 4,
    seed: int = 0,
    checkpoints: str | None = None,
    kinds: tuple[str, ...] = DEMO_KINDS,
    video: bool = True,
) -> dict:
    """Run the demo into ``out``; returns its summary (also ``out/summary.json``)."""
    import torch
    import trimesh

    from graspgen._files import atomic_write_json, atomic_write_text
    from graspgen.cli.demo_train import _render_motion
    from graspgen.pipeline import GraspObject, GraspPipeline, PlausibilityWarning

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pipe = GraspPipeline.load(checkpoints) if checkpoints else GraspPipeline.default()
    source = checkpoints or "the shipped default model (GraspPipeline.default())"
    print(f"[1/4] model: {source} (loaded in {time.perf_counter() - t0:.1f} s)")
    # every object on a 0.8 m table, like the can: the training grasps' objects stand 0.6-1.2 m high
    from graspgen.geometry.support import BoxSupport

    # (scene, object, start angle, start distance, support, hand); every object on a 0.8 m table
    scenes = [(p.stem, GraspObject.from_mesh(p, position=(0.0, 0.0, TABLE), name=p.stem), 0.0, 1.0, "auto", "right")
              for p in demo_objects(out, kinds)]  # fmt: skip
    can = GraspObject.from_mesh(
        trimesh.creation.cylinder(radius=0.035, height=0.14, sections=32), position=(0.0, 0.0, TABLE), name="can"
    )
    table = BoxSupport((0.0, 0.0), size=(1.2, 0.6), height=TABLE, name="can's table")  # the can at its centre
    scenes += [(f"can_{int(a):03d}deg", can, a, 1.0, table, "right") for a in SIDES]
    scenes += [(f"can_{int(a):03d}deg_{d:g}m", can, a, d, table, "right") for d, a in FAR_STARTS]
    scenes += [("can_000deg_left_hand", can, 0.0, 1.0, table, "left")]
    print(f"[2/4] generating {num_samples} motions for each of {len(scenes)} scenes (objects never seen in training)")
    generator = torch.Generator().manual_seed(seed)
    rows, rendered, times = [], [], []
    for i, (scene, obj, angle, distance, support, hand) in enumerate(scenes):
        start_joints, start_markers = pipe.standing_start(obj, distance=distance, angle_deg=angle)
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PlausibilityWarning)  # the table reports them
            motion = pipe.generate(
                obj, start_markers, num_samples, generator=generator, warn=False, support=support, hand=hand
            ).to("cpu")
        times.append(time.perf_counter() - t)
        motion.save(out / f"{scene}.npz")
        rows.append(_scene_row(scene, motion))
        rendered += _render_motion(motion, scene, out, f"{scene}: generated approach and grasp (sample 0)",
                                   video=video and i == 0)  # fmt: skip
        if scene == VIEWER_SCENE:
            rendered += _viewer_and_animation(motion, scene, out)
    print(f"[3/4] rendered {len(rendered)} files; generation took {sum(times):.1f} s "
          f"({sum(times) / len(times):.1f} s a scene of K = {num_samples})")  # fmt: skip
    info = getattr(pipe, "info", {})
    manifest = {}
    bundle = info.get("bundle")
    if bundle and (Path(bundle) / "manifest.json").is_file():
        manifest = json.loads((Path(bundle) / "manifest.json").read_text()).get("default_model", {})
    total = {
        "motions": sum(r["samples"] for r in rows),
        "failing": sum(r["failing"] for r in rows),
        "final_hand_distance_cm": sum(r["final_hand_distance_cm"] * r["samples"] for r in rows)
        / sum(r["samples"] for r in rows),
    }
    text = [
        "# graspgen demo: the shipped model on objects it never saw",
        "",
        f"- command: `graspgen demo --out {out} --num-samples {num_samples} --seed {seed}`",
        f"- model: {source}",
        f"- objects: one synthetic object of each of {', '.join(kinds)} drawn from a random stream the training data "
        f"never uses, each on an automatic {TABLE} m table (1.2 × 0.6 m, its long side towards the start), and a can "
        f"r = 3.5 cm, h = 14 cm at the centre of a fixed 1.2 × 0.6 m, {TABLE} m table, from four sides 1 m away, "
        "from 2.5 m and 5 m, and with the left hand; every start a standing pose facing the object",
        f"- {total['motions']} motions, {total['failing']} fail a plausibility check; mean final hand–object distance "
        f"{total['final_hand_distance_cm']:.2f} cm",
        "",
        _table(rows),
        "",
        "Checks (`graspgen.metrics.plausibility.check_motion`, docs/metrics.md): the grasping hand's markers at the "
        "grasp (distance to the object, deepest inside it), the most body markers inside the table in any frame "
        "(more than 1 mm deep), the lowest foot marker at start and grasp, heel skating over the motion, the "
        "largest bone-length deviation from the training bodies in any frame (a property of the start body: one "
        "body from start to grasp).",
    ]
    if manifest.get("evaluation"):
        text += ["", "The shipped model's own evaluation on the synthetic test split is in its bundle "
                 "(`graspgen/models/default/evaluation.md`) and in docs/default-model.md."]  # fmt: skip
    atomic_write_text(out / "results.md", "\n".join(text) + "\n")
    print("[4/4] plausibility of every motion -> " + str(out / "results.md"))
    print(_table(rows))
    summary = {"out": str(out), "seconds": round(time.perf_counter() - t0, 1), "model": source,
               "generation_seconds": [round(t, 2) for t in times], "scenes": rows, "total": total,
               "rendered": rendered}  # fmt: skip
    atomic_write_json(out / "summary.json", summary)
    print(f"done in {summary['seconds']:.0f} s: {out / 'results.md'}, pictures: {', '.join(rendered[:4])}, ...")
    if (out / f"{VIEWER_SCENE}.html").is_file():
        print(f"look at it: open {out / VIEWER_SCENE}.html in a browser, or `graspgen view {out / VIEWER_SCENE}.npz`")
    return summary


def _viewer_and_animation(motion, stem: str, out: Path) -> list[str]:
    """``<stem>.html`` (the browser viewer, offline, every sample) and ``<stem>.glb`` (sample 0 animated)."""
    from graspgen.export import write_motion_glb
    from graspgen.viz import write_viewer_html

    write_viewer_html(out / f"{stem}.html", motion)
    write_motion_glb(out / f"{stem}.glb", motion, 0)
    return [f"{stem}.html", f"{stem}.glb"]
