"""``graspgen demo-train``: train the three stages briefly and run them end to end on the built-in
synthetic data (also ``make demo-train``; ``graspgen demo`` runs the shipped model instead).

1. builds the ``small`` synthetic caches (a stand-in for GRAB/AMASS, docs/synthetic.md);
2. fits the marker → joint regressor on the synthetic motions;
3. trains the three stages briefly on the CPU (or GPU) — GraspPoseVAE (grasp poses),
   TemporalInfilling and LiftUp (the frames of the grasping motions, whose reaching poses the
   walking-and-turning motion cache lacks);
4. chains them in a :class:`GraspPipeline`, saved as one bundle (``out/checkpoints/``, what
   ``graspgen generate --checkpoints`` reads), and generates K grasping motions towards held-out
   test objects from the start poses of test clips, and towards a can from four sides;
5. renders pictures and a video of them, and runs the evaluation harness (``graspgen evaluate``)
   on the test split: the paper's grasp-pose and motion tables with their baseline rows.

Every step keeps its result under ``out/`` and is skipped when it is already there, so an
interrupted demo resumes where it stopped.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from graspgen.pipeline.placement import standing_body_of

__all__ = ["DemoSettings", "add_arguments", "run", "run_demo"]

_log = logging.getLogger(__name__)


@dataclass
class DemoSettings:
    """How much the demo trains and generates.

    Attributes:
        size: synthetic data size (``tiny`` for a smoke run, ``small`` for the demo).
        pose_steps, infill_steps, liftup_steps: optimiser steps per stage.
        batch_size: training batch size.
        num_samples: K motions generated (and rendered) per test clip.
        eval_num_samples: K of the evaluation's learned rows (the paper's best-of-10 protocol).
        num_clips: test clips (objects) to generate and render motions for.
        eval_limit: test items per table in the evaluation (``None``: the whole test split).
        video: also write an MP4 of the first motion.
    """

    size: str = "small"
    pose_steps: int = 450
    infill_steps: int = 150
    liftup_steps: int = 1500
    batch_size: int = 16
    num_samples: int = 4
    eval_num_samples: int = 10
    num_clips: int = 2
    eval_limit: int | None = 6
    video: bool = True


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = DemoSettings()
    parser.add_argument("--out", default="demo_train_out", help="output folder (reused: finished steps are skipped)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", default=d.size, choices=("tiny", "small", "medium"), help="synthetic data size")
    parser.add_argument("--pose-steps", type=int, default=d.pose_steps)
    parser.add_argument("--infill-steps", type=int, default=d.infill_steps)
    parser.add_argument("--liftup-steps", type=int, default=d.liftup_steps)
    parser.add_argument("--batch-size", type=int, default=d.batch_size)
    parser.add_argument("--num-samples", type=int, default=d.num_samples, help="motions per test clip (K)")
    parser.add_argument(
        "--eval-num-samples",
        type=int,
        default=d.eval_num_samples,
        help="K of the evaluation's learned rows (best of K)",
    )
    parser.add_argument("--num-clips", type=int, default=d.num_clips, help="test clips to generate and render for")
    parser.add_argument("--eval-limit", type=int, default=d.eval_limit, help="test items per evaluation table (0: all)")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    settings = DemoSettings(
        size=args.size,
        pose_steps=args.pose_steps,
        infill_steps=args.infill_steps,
        liftup_steps=args.liftup_steps,
        batch_size=args.batch_size,
        num_samples=args.num_samples,
        eval_num_samples=args.eval_num_samples,
        num_clips=args.num_clips,
        eval_limit=args.eval_limit or None,
        video=not args.no_video,
    )
    run_demo(out=args.out, seed=args.seed, settings=settings, progress=not args.no_progress)
    return 0


def _accelerator() -> str:
    return "gpu" if torch.cuda.is_available() else "cpu"


def _device() -> str:
    return "cuda" if torch.cuda.is_available() else "cpu"


def _train_or_load(
    name: str,
    module_cls,
    make_module,
    datamodule,
    steps: int,
    ckpt_dir: Path,
    log_dir: Path,
    progress: bool,
    seed: int = 0,
):
    """Train ``make_module()`` for ``steps`` steps, or load the checkpoint a previous run left.

    Seeded here, so a stage trains the same whether the others were trained or reused in this run."""
    import lightning as L
    from lightning.pytorch.loggers import CSVLogger

    from graspgen._files import atomic_path

    ckpt = ckpt_dir / f"{name}.ckpt"
    if ckpt.is_file():
        from graspgen.stages import load_stage_checkpoint

        print(f"  {name}: reusing {ckpt}")
        return load_stage_checkpoint(module_cls, ckpt)
    L.seed_everything(seed, verbose=False)
    module = make_module()
    start = time.perf_counter()
    common = dict(accelerator=_accelerator(), devices=1, enable_progress_bar=progress, enable_model_summary=False)
    # No validation during the short fit (it would dominate its time); one pass at the end.
    trainer = L.Trainer(
        max_steps=steps, logger=CSVLogger(str(log_dir), name=name), enable_checkpointing=False,
        limit_val_batches=0, num_sanity_val_steps=0, log_every_n_steps=5, gradient_clip_val=1.0, **common,
    )  # fmt: skip
    trainer.fit(module, datamodule=datamodule)
    val = L.Trainer(logger=False, limit_val_batches=4, **common).validate(module, datamodule=datamodule, verbose=False)
    with atomic_path(ckpt) as tmp:
        trainer.save_checkpoint(tmp)
    loss = val[0].get("val/loss", float("nan")) if val else float("nan")
    print(f"  {name}: trained {steps} steps in {time.perf_counter() - start:.0f} s, val/loss {loss:.4f} -> {ckpt}")
    return module.cpu().eval()


def run_demo(
    out: str | os.PathLike = "demo_train_out",
    seed: int = 0,
    settings: DemoSettings | None = None,
    progress: bool = True,
) -> dict:
    """Run the demo into ``out`` and return its summary (also written to ``out/summary.json``)."""
    import lightning as L

    from graspgen.body.regressor import MarkerToJoints
    from graspgen.data import FramesDataModule, GraspMotionDataModule, GraspPoseDataModule
    from graspgen.data.cache import GraspPoseCache, MotionCache, atomic_write_json
    from graspgen.data.regressor import JointRegressor, fit_and_save_regressor
    from graspgen.evaluate import EvaluationInputs, EvaluationSettings, run_evaluation
    from graspgen.metrics.plausibility import BodyReference
    from graspgen.nn import (
        GraspPoseLoss,
        LiftUpTransformer,
        PointCloudEncoder,
        SpatioTemporalTransformer,
    )
    from graspgen.pipeline.pipeline import GraspPipeline
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling
    from graspgen.synthetic import build_synthetic

    s = settings or DemoSettings()
    out = Path(out)
    data, ckpts, logs = out / "data", out / "checkpoints", out / "logs"
    out.mkdir(parents=True, exist_ok=True)
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
    for message in (".*LeafSpec.*", ".*smaller than the logging interval.*", ".*does not have many workers.*"):
        warnings.filterwarnings("ignore", message=message)
    L.seed_everything(seed, verbose=False)
    t0 = time.perf_counter()

    print(f"[1/5] synthetic data ({s.size}) -> {data}")
    stats = build_synthetic(data, size=s.size, seed=seed, progress=progress)
    grasp_stats = stats.get("grasps", {})
    if "acceptance_rate" in grasp_stats:
        print(f"  grasp acceptance rate {grasp_stats['acceptance_rate']:.0%}")

    print("[2/5] marker -> joint regressor")
    try:
        regressor = JointRegressor.load(data / "motion")
    except Exception:
        regressor = fit_and_save_regressor(data / "motion")
    print("  " + ", ".join(f"{k} {v * 100:.2f} cm" for k, v in regressor.errors.items() if k.endswith("mpjpe")))

    print(f"[3/5] training the three stages ({_accelerator()})")
    pose = _train_or_load(
        "grasp_pose", GraspPoseVAE,
        # Small and quick; a low KL weight and a heavy marker term keep the samples body-shaped in a
        # short run (the small grasp split is 8 steps an epoch: the schedule is in epochs). The
        # refiner is given as a spec, so the VAE builds it between its decoder and contact heads
        # and the demo's seeded initialisation (and results) stay those of earlier versions.
        lambda: GraspPoseVAE(
            dim=32, encoder_depth=1, decoder_depth=1, attention_points=128,
            object_encoder=PointCloudEncoder(num_centers=(64, 16), neighbors=16, dim=32, point_dim=32, global_dim=32),
            backbone={"class_path": "graspgen.nn.MaskedMarkerTransformer", "init_args": {"dim": 32, "depth": 2}},
            loss=GraspPoseLoss(marker_weight=10.0, kl_max=0.005, kl_anneal_epochs=40),
            lr=2e-3, lr_milestones=(45, 60), lr_gamma=0.3,
        ),
        GraspPoseDataModule(str(data), batch_size=s.batch_size), s.pose_steps, ckpts, logs, progress, seed,
    )  # fmt: skip
    infill = _train_or_load(
        "infilling", TemporalInfilling,
        lambda: TemporalInfilling(backbone=SpatioTemporalTransformer(dim=32, depth=2, num_heads=4), lr=1e-3),
        GraspMotionDataModule(str(data), batch_size=s.batch_size), s.infill_steps, ckpts, logs, progress, seed,
    )  # fmt: skip
    liftup = _train_or_load(
        "liftup", LiftUp,
        lambda: LiftUp(backbone=LiftUpTransformer(dim=64, depth=3, decoder_depth=1), lr=2e-3, lr_schedule="cosine"),
        FramesDataModule(str(data / "grasp_motion"), batch_size=s.batch_size),
        s.liftup_steps, ckpts, logs, progress, seed,
    )  # fmt: skip
    reference = BodyReference.from_motion_cache(
        data / "motion", grasp_motion_dir=data / "grasp_motion", grasp_pose_dir=data / "grasp_pose"
    )
    pipeline = GraspPipeline(
        pose.eval(), infill.eval(), liftup.eval(), MarkerToJoints(regressor.weights),
        reference=reference, standing_body=standing_body_of(MotionCache.open(data / "grasp_motion")),
    ).eval()  # fmt: skip
    pipeline.save(
        ckpts,
        training_data={"synthetic": str(data), "size": s.size, "seed": seed},
        settings={"steps": {"grasp_pose": s.pose_steps, "infilling": s.infill_steps, "liftup": s.liftup_steps}},
    )

    print(
        f"[4/5] generating {s.num_samples} motions for each of {s.num_clips} test clips and a can from 4 sides -> {out}"
    )
    rendered = _generate_and_render(
        pipeline, MotionCache.open(data / "grasp_motion"), GraspPoseCache.open(data / "grasp_pose"), s, seed, out
    )
    sides = _four_sides(pipeline, s, seed, out)
    rendered += sides.pop("rendered")

    print(f"[5/5] evaluation on the test split (first {s.eval_limit or 'all'} items per table) -> {out / 'eval'}")
    results = run_evaluation(
        EvaluationInputs(
            data=str(data), out=str(out / "eval"),
            pose_ckpt=str(ckpts / "grasp_pose.ckpt"), infill_ckpt=str(ckpts / "infilling.ckpt"),
            liftup_ckpt=str(ckpts / "liftup.ckpt"),
            settings=EvaluationSettings(num_samples=s.eval_num_samples, seed=seed, limit=s.eval_limit, device=_device(),
                                        progress=progress),
        )
    )  # fmt: skip
    print((out / "eval" / "results.md").read_text())
    summary = {
        "out": str(out),
        "seconds": round(time.perf_counter() - t0, 1),
        "settings": s.__dict__,
        "regressor_errors_m": regressor.errors,
        "synthetic": stats,
        "rendered": rendered,
        "four_sides": sides,
        "evaluation": {"grasp_pose": results["grasp_pose"], "motion": results["motion"]},
    }
    atomic_write_json(out / "summary.json", summary)
    print(f"done in {summary['seconds']:.0f} s: {out / 'summary.json'}, {out / 'eval' / 'results.md'}, pictures: "
          + ", ".join(rendered))  # fmt: skip
    return summary


# an earlier name of graspgen.pipeline.placement.standing_body_of (a train-default run of commit
# 9c54f85 imports it from here when it writes its bundle)
_standing_body = standing_body_of


def _steps_line(motion) -> str:
    """Which foot of sample 0 swings in which frames (1-based, as the pictures label them)."""
    steps = motion.metadata.get("steps")
    if not steps:
        return "no steps"
    return ", ".join(f"{s['foot']} {s['frames'][0] + 1}–{s['frames'][1] + 1}" for s in steps[0]["swings"])


def _render_motion(motion, stem: str, out: Path, title: str, video: bool) -> list[str]:
    """``<stem>_grasps.png`` (contact sheet), ``<stem>_motion.png`` (strip of sample 0) and,
    with ``video``, ``<stem>_motion.mp4``; returns the file names. Prints sample 0's steps."""
    print(f"  {stem}_motion.png, sample 0 steps (frames): {_steps_line(motion)}")
    from graspgen.cli.render import _object_kwargs
    from graspgen.viz import render_grasps, render_motion_strip, render_motion_video

    obj = _object_kwargs(motion)  # the object, and the table or shelf under it when there is one
    files = [f"{stem}_grasps.png", f"{stem}_motion.png"]
    render_grasps(out / files[0], motion.grasp_markers, motion.grasp_joints, motion.marker_contact, **obj,
                  titles=[f"sample {k}: score {sc['score']:.2f}" for k, sc in enumerate(motion.metadata["scores"])],
                  hand=motion.metadata.get("hand", "right"))  # fmt: skip
    render_motion_strip(
        out / files[1], motion.joints[0], motion.markers[0], **obj, marker_contact=motion.marker_contact[0], title=title
    )
    if video:
        files.append(f"{stem}_motion.mp4")
        render_motion_video(
            out / files[-1],
            motion.joints[0],
            motion.markers[0],
            **obj,
            marker_contact=motion.marker_contact[0],
            progress=False,
        )
    return files


def _generate_and_render(pipeline, clips, poses, s: DemoSettings, seed: int, out: Path) -> list[str]:
    """Generate ``s.num_samples`` motions from the start pose of each of the first test clips
    towards its object (posed as at the clip's grasp) and render them; returns the file names."""
    import trimesh

    from graspgen.pipeline import GraspObject
    from graspgen.viz import render_motion_strip

    names = [o["name"] for o in poses.objects]
    test = [q for q in clips.sequences if q["split"] == "test" and q.get("object") in names]
    if not test:
        raise RuntimeError(f"{clips.path}: no test clips with a known object")
    pipeline = pipeline.to(_device())
    generator = torch.Generator().manual_seed(seed)
    written: list[str] = []
    for i, clip in enumerate(test[: s.num_clips]):
        rows = slice(clip["start"], clip["start"] + clip["length"])
        gt_joints = torch.from_numpy(np.array(clips.joints[rows]))
        gt_markers = torch.from_numpy(np.array(clips.markers[rows]))
        r = torch.from_numpy(np.array(clips.object_rotation[rows][-1]))
        t = torch.from_numpy(np.array(clips.object_transl[rows][-1]))
        oid = names.index(clip["object"])
        mesh = trimesh.load(poses.path / poses.objects[oid]["mesh"], process=False)
        obj = GraspObject(
            torch.from_numpy(np.array(poses.object_points[oid])) @ r.T + t,
            torch.from_numpy(np.array(poses.object_normals[oid])) @ r.T,
            torch.from_numpy(np.asarray(mesh.vertices, dtype=np.float32)) @ r.T + t,
            torch.from_numpy(np.asarray(mesh.faces, dtype=np.int64)),
            name=clip["object"],
        )
        motion = pipeline.generate(  # the recorded clip has no table
            obj, gt_joints[0], num_samples=s.num_samples, generator=generator, warn=False, support=None
        ).to("cpu")
        stem = f"clip{i}_{clip['object']}"
        written += _render_motion(
            motion, stem, out, f"generated approach and grasp (sample 0): {clip['object']}", video=s.video and i == 0
        )
        written.append(f"{stem}_ground_truth.png")
        render_motion_strip(
            out / written[-1],
            gt_joints,
            gt_markers,
            obj.vertices,
            obj.faces,
            title=f"ground-truth clip: {clip['object']}",
        )
    return written


def _four_sides(pipeline, s: DemoSettings, seed: int, out: Path) -> dict:
    """A can (r = 3.5 cm, h = 14 cm) on a 0.8 m table, a standing start 1 m away on each of four
    sides, facing it; K motions each. Returns per side the angle between object → grasp pelvis
    and object → start (placement), the final right hand–object distance, the lowest foot marker
    over the motion, and the files rendered for the first side."""
    import trimesh

    from graspgen.metrics.plausibility import foot_height, hand_object_distance
    from graspgen.pipeline import GraspObject

    can = GraspObject.from_mesh(
        trimesh.creation.cylinder(radius=0.035, height=0.14, sections=32), position=(0.0, 0.0, 0.8), name="can"
    )
    pipeline = pipeline.to(_device())
    generator = torch.Generator().manual_seed(seed)
    report = {"object": "can r=3.5 cm h=14 cm on a 0.8 m table, starts 1 m away facing it", "sides": [], "rendered": []}
    for angle in (0.0, 90.0, 180.0, 270.0):
        start, _ = pipeline.standing_start(can, 1.0, angle)
        motion = pipeline.generate(can, start, num_samples=s.num_samples, generator=generator, warn=False).to("cpu")
        centre = can.centroid[:2]
        to_grasp, to_start = motion.grasp_joints[:, 0, :2] - centre, start[0, :2] - centre
        cos = torch.nn.functional.cosine_similarity(to_grasp, to_start.expand_as(to_grasp), dim=-1).clamp(-1, 1)
        hand = hand_object_distance(motion.markers[:, -1], can.points, can.normals)
        feet = foot_height(motion.markers).amin(dim=1)  # (K,) lowest over each motion
        report["sides"].append({
            "angle_deg": angle,
            "placement_error_deg": [round(float(torch.rad2deg(torch.arccos(c))), 2) for c in cos],
            "final_hand_distance_cm": [round(float(h) * 100, 2) for h in hand],
            "lowest_foot_marker_cm": [round(float(f) * 100, 2) for f in feet],
            "failed_checks": [p["failed"] for p in motion.metadata["plausibility"]],
        })  # fmt: skip
        if angle == 0.0:
            report["rendered"] += _render_motion(
                motion, "can", out, "generated approach and grasp: can, start 1 m at +x", video=False
            )
    hands = [h for side in report["sides"] for h in side["final_hand_distance_cm"]]
    report["median_final_hand_distance_cm"] = float(np.median(hands))
    median, worst = (
        report["median_final_hand_distance_cm"],
        max(max(side["placement_error_deg"]) for side in report["sides"]),
    )
    print(f"  can from 4 sides: median final right hand–can distance {median:.1f} cm, placement error ≤ {worst:.1f}°")
    return report
