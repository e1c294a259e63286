"""The end-to-end demo on the built-in synthetic data (``graspgen demo`` / ``make demo``).

1. builds the ``small`` synthetic caches (a stand-in for GRAB/AMASS, docs/synthetic.md);
2. fits the marker → joint regressor on the synthetic motions;
3. trains the three stages briefly on the CPU (or GPU) — GraspPoseVAE, TemporalInfilling, LiftUp;
4. chains them in a :class:`GraspPipeline` and generates K grasping motions towards held-out
   test objects from the start poses of test clips;
5. measures them (contact, penetration, diversity; motion error against the ground-truth clip
   next to linear interpolation) and renders pictures and a video.

Every step keeps its result under ``out/`` and is skipped when it is already there, so an
interrupted demo resumes where it stopped.
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

__all__ = ["DemoSettings", "run_demo"]

_log = logging.getLogger(__name__)


@dataclass
class DemoSettings:
    """How much the demo trains and generates.

    Attributes:
        size: synthetic data size (``tiny`` for a smoke run, ``small`` for the demo).
        pose_steps, infill_steps, liftup_steps: optimiser steps per stage.
        batch_size: training batch size.
        num_samples: K motions generated per test clip.
        num_clips: test clips (objects) to generate for.
        video: also write an MP4 of the first motion.
    """

    size: str = "small"
    pose_steps: int = 400
    infill_steps: int = 300
    liftup_steps: int = 300
    batch_size: int = 32
    num_samples: int = 4
    num_clips: int = 2
    video: bool = True


def _accelerator() -> str:
    return "gpu" if torch.cuda.is_available() else "cpu"


def _train_or_load(name: str, module_cls, make_module, datamodule, steps: int, ckpt_dir: Path, log_dir: Path, progress: bool):
    """Train ``make_module()`` for ``steps`` steps, or load the checkpoint a previous run left."""
    import lightning as L
    from lightning.pytorch.loggers import CSVLogger

    ckpt = ckpt_dir / f"{name}.ckpt"
    if ckpt.is_file():
        print(f"  {name}: reusing {ckpt}")
        return module_cls.load_from_checkpoint(ckpt, map_location="cpu", weights_only=True)
    module = make_module()
    start = time.perf_counter()
    trainer = L.Trainer(
        max_steps=steps,
        accelerator=_accelerator(),
        devices=1,
        logger=CSVLogger(str(log_dir), name=name),
        enable_checkpointing=False,
        enable_progress_bar=progress,
        enable_model_summary=False,
        limit_val_batches=2,
        num_sanity_val_steps=0,
        log_every_n_steps=10,
        gradient_clip_val=1.0,
    )
    trainer.fit(module, datamodule=datamodule)
    val = trainer.validate(module, datamodule=datamodule, verbose=False)
    ckpt_dir.mkdir(parents=True, exist_ok=True)
    tmp = ckpt.with_name(ckpt.name + ".tmp")
    trainer.save_checkpoint(tmp)
    os.replace(tmp, ckpt)
    loss = val[0].get("val/loss", float("nan")) if val else float("nan")
    print(f"  {name}: trained {steps} steps in {time.perf_counter() - start:.0f} s, val/loss {loss:.4f} -> {ckpt}")
    return module.cpu().eval()


def run_demo(out: str | os.PathLike = "demo_out", seed: int = 0, settings: DemoSettings | None = None, progress: bool = True) -> dict:
    """Run the demo into ``out`` and return its summary (also written to ``out/summary.json``)."""
    import lightning as L

    from graspgen.data import FramesDataModule, GraspMotionDataModule, GraspPoseDataModule
    from graspgen.data.cache import GraspPoseCache, MotionCache, atomic_write_json
    from graspgen.data.regressor import JointRegressor, MarkerToJoints, fit_and_save_regressor
    from graspgen.data.synthetic import build_synthetic
    from graspgen.pipeline.pipeline import GraspPipeline
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    s = settings or DemoSettings()
    out = Path(out)
    data, ckpts, logs = out / "data", out / "checkpoints", out / "logs"
    out.mkdir(parents=True, exist_ok=True)
    logging.getLogger("lightning.pytorch").setLevel(logging.WARNING)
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
        lambda: GraspPoseVAE(encoder_depth=2, decoder_depth=2, refiner_depth=3, object_centers=(256, 64), kl_anneal_epochs=10, lr_milestones=(1000,)),
        GraspPoseDataModule(str(data), batch_size=s.batch_size), s.pose_steps, ckpts, logs, progress,
    )  # fmt: skip
    infill = _train_or_load(
        "infilling", TemporalInfilling,
        lambda: TemporalInfilling(dim=64, depth=3, num_heads=4, lr=1e-3),
        GraspMotionDataModule(str(data), batch_size=s.batch_size), s.infill_steps, ckpts, logs, progress,
    )  # fmt: skip
    liftup = _train_or_load(
        "liftup", LiftUp,
        lambda: LiftUp(dim=64, depth=3, decoder_depth=2, lr=1e-3),
        FramesDataModule(str(data), batch_size=s.batch_size), s.liftup_steps, ckpts, logs, progress,
    )  # fmt: skip
    pipeline = GraspPipeline(pose.eval(), infill.eval(), liftup.eval(), MarkerToJoints(regressor.weights)).eval()

    print(f"[4/5] generating {s.num_samples} motions for each of {s.num_clips} test clips")
    results = _generate_and_measure(pipeline, MotionCache.open(data / "grasp_motion"), GraspPoseCache.open(data / "grasp_pose"), s, seed, out)

    print("[5/5] summary")
    summary = {
        "out": str(out),
        "seconds": round(time.perf_counter() - t0, 1),
        "settings": s.__dict__,
        "regressor_errors_m": regressor.errors,
        "synthetic": stats,
        "clips": results,
    }
    atomic_write_json(out / "summary.json", summary)
    _print_table(results)
    print(f"wrote {out / 'summary.json'} and pictures in {out}")
    return summary


def _generate_and_measure(pipeline, clips, poses, s: DemoSettings, seed: int, out: Path) -> list[dict]:
    import trimesh

    from graspgen.body import FOOT_JOINTS, load_marker_set
    from graspgen.geometry import linear_interpolation
    from graspgen.geometry.sdf import MeshSDF
    from graspgen.metrics import functional as F
    from graspgen.viz import render_grid, render_motion_strip, render_motion_video

    markers = load_marker_set("f15_p22")
    names = [o["name"] for o in poses.objects]
    test = [q for q in clips.sequences if q["split"] == "test" and q.get("object") in names]
    if not test:
        raise RuntimeError(f"{clips.path}: no test clips with a known object")
    results = []
    generator = torch.Generator().manual_seed(seed)
    for i, clip in enumerate(test[: s.num_clips]):
        rows = slice(clip["start"], clip["start"] + clip["length"])
        gt_joints = torch.from_numpy(np.array(clips.joints[rows]))
        gt_markers = torch.from_numpy(np.array(clips.markers[rows]))
        r = torch.from_numpy(np.array(clips.object_rotation[rows][-1]))
        t = torch.from_numpy(np.array(clips.object_transl[rows][-1]))
        oid = names.index(clip["object"])
        points = torch.from_numpy(np.array(poses.object_points[oid])) @ r.T + t
        normals = torch.from_numpy(np.array(poses.object_normals[oid])) @ r.T
        mesh = trimesh.load(poses.path / poses.objects[oid]["mesh"], process=False)
        mesh.vertices = mesh.vertices @ r.numpy().T.astype(np.float64) + t.numpy()
        sdf = MeshSDF.from_trimesh(mesh)

        motion = pipeline.generate(points, normals, gt_joints[0], num_samples=s.num_samples, generator=generator)
        hand = motion.grasp_markers[:, markers.right_hand]
        # The same stages on the ground-truth end pose, next to linear interpolation.
        with torch.no_grad():
            refined = pipeline.infill.infill(gt_joints[:1], gt_joints[-1:])
        linear = linear_interpolation(gt_joints[:1], gt_joints[-1:], gt_joints.shape[0])
        feet = list(FOOT_JOINTS[:2])  # ankles
        res = {
            "object": clip["object"],
            "clip": clip["name"],
            "contact_ratio_pct": float(F.contact_ratio(hand, sdf)) * 100,
            "penetration_cm": float(F.penetration_depth(hand, sdf)) * 100,
            "apd": float(F.apd(motion.grasp_markers)),
            "ade_infill_m": float(F.ade(refined, gt_joints[None])),
            "ade_linear_m": float(F.ade(linear, gt_joints[None])),
            "skating_infill": float(F.foot_skating(refined[:, :, feet])),
            "skating_linear": float(F.foot_skating(linear[:, :, feet])),
            "skating_gt": float(F.foot_skating(gt_joints[None][:, :, feet])),
        }
        results.append(res)
        stem = f"clip{i}_{clip['object']}"
        render_grid(
            out / f"{stem}_grasps.png",
            [{"markers": motion.grasp_markers[k], "object_vertices": mesh.vertices, "object_faces": mesh.faces,
              "title": f"sample {k}: contact {res['contact_ratio_pct']:.0f}%"} for k in range(motion.num_samples)],
            columns=min(4, motion.num_samples),
        )  # fmt: skip
        render_motion_strip(out / f"{stem}_motion.png", motion.joints[0], motion.markers[0], mesh.vertices, mesh.faces,
                            title=f"generated approach and grasp: {clip['object']}")  # fmt: skip
        render_motion_strip(out / f"{stem}_ground_truth.png", gt_joints, gt_markers, mesh.vertices, mesh.faces,
                            title=f"ground-truth clip: {clip['object']}")  # fmt: skip
        if s.video and i == 0:
            render_motion_video(out / f"{stem}_motion.mp4", motion.joints[0], motion.markers[0], mesh.vertices, mesh.faces,
                                progress=False)  # fmt: skip
    return results


def _print_table(results: list[dict]) -> None:
    cols = [
        ("object", "object", "{}"),
        ("contact_ratio_pct", "contact %", "{:.1f}"),
        ("penetration_cm", "penetr. cm", "{:.2f}"),
        ("apd", "APD", "{:.3f}"),
        ("ade_infill_m", "ADE infill", "{:.3f}"),
        ("ade_linear_m", "ADE linear", "{:.3f}"),
        ("skating_infill", "skate infill", "{:.3f}"),
        ("skating_linear", "skate linear", "{:.3f}"),
    ]
    print("  " + " | ".join(h for _, h, _ in cols))
    for r in results:
        print("  " + " | ".join(fmt.format(r[k]).rjust(len(h)) for k, h, fmt in cols))
