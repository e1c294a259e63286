"""The pretraining ablation: the plan of runs and running them (``graspgen ablate``).

For each stage — GraspPoseVAE (its refiner ``backbone`` is pretrained by MaskedMarkerPretraining),
TemporalInfilling (MotionDenoisingPretraining) and LiftUp (LiftUpPretraining) — the backbone is
pretrained once (seed 0) on the synthetic ``motion`` cache, and the stage is fine-tuned on the
grasping caches (``grasp_pose`` / ``grasp_motion``) **from scratch** and **from that
checkpoint**, on 100 % and 10 % of the training split, over several seeds; plus the paper's
infilling loss ablation (full loss, −L_acc, −L_foot, −both; pretrained, 100 %).

Scratch and pretrained runs of a stage are built by the same call with the same arguments
(:func:`build_stage`); only ``backbone_ckpt`` differs, and the pretraining backbone is built
from the stage backbone's own constructor arguments (:func:`backbone_spec`), so the two differ
only in the initialisation. Same steps, data, fraction subset (``fraction_seed`` = the run's
seed) and seed.

Every run writes ``<out>/runs/<name>.json`` atomically when it finishes; a rerun skips the runs
whose JSON is there with the same settings fingerprint, so an interrupted ablation resumes.
Pretraining checkpoints are ``<out>/pretrain/<stage>.ckpt``.
"""

from __future__ import annotations

import json
import logging
import math
import os
import platform
import sys
import time
import traceback
import warnings
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from datetime import datetime, timezone
from pathlib import Path

from graspgen._files import atomic_path
from graspgen.ablation.records import (
    LOSS_VARIANTS,
    PRETRAINING_CLASSES,
    STAGE_CLASSES,
    STAGES,
    VAL_METRIC,
    RunSpec,
    write_json_atomic,
)
from graspgen.ablation.report import write_report
from graspgen.ablation.sizes import AblationSizes

__all__ = [
    "STAGES",
    "LOSS_VARIANTS",
    "RunSpec",
    "plan_runs",
    "build_stage",
    "backbone_spec",
    "build_pretraining",
    "build_datamodule",
    "execute_run",
    "run_ablation",
    "write_json_atomic",
]

_log = logging.getLogger(__name__)


def plan_runs(sizes: AblationSizes) -> list[RunSpec]:
    """Every run, in the order they are started: the pretrainings, then seed by seed the
    stage × init × fraction grid and the loss-ablation rows (the full-loss row is the
    pretrained 100 % infilling run, not run twice)."""
    runs = [RunSpec("pretrain", stage) for stage in STAGES]
    for seed in range(sizes.seeds):
        for fraction in sizes.fractions:
            for stage in STAGES:
                for init in ("scratch", "pretrained"):
                    runs.append(RunSpec("finetune", stage, init, float(fraction), seed))
        for loss in LOSS_VARIANTS:
            if loss != "full":
                runs.append(RunSpec("finetune", "infilling", "pretrained", 1.0, seed, loss))
    return runs


# ---------------------------------------------------------------------------------------------
# models and data


def pose_lr_milestones(s: AblationSizes, train_size: int) -> tuple[int, ...]:
    """The VAE's learning-rate drops (×0.3, per epoch) at 60 % and 85 % of the run's steps, in
    epochs of a training split of ``train_size`` grasps (so 10 % and 100 % runs decay alike)."""
    per_epoch = max(1, math.ceil(train_size / s.batch_size))
    epochs = s.pose_steps / per_epoch
    first = max(1, round(0.6 * epochs))
    return (first, max(first + 1, round(0.85 * epochs)))


def build_stage(
    stage: str, s: AblationSizes, backbone_ckpt: str | None = None, loss: str = "full", train_size: int | None = None
):
    """The stage module for ``stage`` at sizes ``s``; ``backbone_ckpt`` is the only argument
    that differs between a scratch and a pretrained run (``train_size``, the fine-tuning
    split's, sets the VAE's per-epoch schedule; the same for both).

    Schedules follow the steps, not the data size (so 10 % and 100 % runs train alike): the
    VAE's KL weight is ``pose_kl_max`` from the first step and its learning rate drops at 60 %
    and 85 % of the steps (:func:`pose_lr_milestones`); infilling and LiftUp use a per-step
    cosine schedule over the run.
    """
    from graspgen.nn import GraspPoseLoss, InfillingLoss, PointCloudEncoder
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    # the same architecture from scratch and pretrained; a spec, so each stage builds its backbone
    # where it always did and seeded runs initialise as in earlier versions
    backbone = backbone_spec(stage, s)
    if stage == "grasp_pose":
        milestones = pose_lr_milestones(s, train_size) if train_size else (10**9,)
        d = s.pose_dim
        return GraspPoseVAE(
            dim=d, encoder_depth=s.pose_encoder_depth, decoder_depth=s.pose_decoder_depth,
            attention_points=s.pose_attention_points,
            object_encoder=PointCloudEncoder(
                num_centers=tuple(s.pose_object_centers), neighbors=s.pose_object_neighbors,
                dim=d, point_dim=d, global_dim=d
            ),
            backbone=backbone,
            loss=GraspPoseLoss(marker_weight=s.pose_marker_weight, kl_max=s.pose_kl_max, kl_anneal_epochs=1),
            lr=s.pose_lr, lr_milestones=milestones, lr_gamma=0.3, eval_num_samples=0, backbone_ckpt=backbone_ckpt,
        )  # fmt: skip
    if stage == "infilling":
        return TemporalInfilling(
            backbone=backbone, loss=InfillingLoss(**LOSS_VARIANTS[loss]), lr=s.infill_lr, lr_schedule="cosine",
            backbone_ckpt=backbone_ckpt,
        )  # fmt: skip
    return LiftUp(backbone=backbone, lr=s.liftup_lr, lr_schedule="cosine", backbone_ckpt=backbone_ckpt)


def backbone_spec(stage: str, s: AblationSizes) -> dict:
    """The ``{"class_path", "init_args"}`` of ``stage``'s backbone at sizes ``s``: what the
    pretraining task trains and the stage fine-tunes (so the checkpoint loads strictly)."""
    if stage == "grasp_pose":
        cls, args = "MaskedMarkerTransformer", dict(dim=s.pose_refiner_dim, depth=s.pose_refiner_depth,
                                                    num_heads=s.pose_refiner_heads)  # fmt: skip
    elif stage == "infilling":
        cls, args = "SpatioTemporalTransformer", dict(dim=s.infill_dim, depth=s.infill_depth,
                                                      num_heads=s.infill_heads, residual=s.infill_residual)  # fmt: skip
    elif stage == "liftup":
        cls, args = "LiftUpTransformer", dict(dim=s.liftup_dim, depth=s.liftup_depth, num_heads=s.liftup_heads,
                                              decoder_depth=s.liftup_decoder_depth)  # fmt: skip
    else:
        raise ValueError(f"unknown stage {stage!r}; expected one of {STAGES}")
    return {"class_path": f"graspgen.nn.{cls}", "init_args": args}


def build_pretraining(stage: str, s: AblationSizes):
    """The pretraining task of ``stage``, its backbone built from the stage backbone's own
    constructor arguments (the stage is built first, as earlier versions did, so seeded
    pretraining runs initialise as they did)."""
    from graspgen.pretrain import (
        LiftUpPretraining,
        MaskedMarkerPretraining,
        MotionDenoisingPretraining,
    )

    reference = build_stage(stage, s).backbone
    backbone = type(reference)(**dict(reference.config))
    steps = s.pretrain_steps(stage)
    warmup = max(1, steps // 20)
    if stage == "grasp_pose":
        return MaskedMarkerPretraining(backbone=backbone, lr=s.pose_pretrain_lr, warmup_steps=warmup)
    if stage == "infilling":
        return MotionDenoisingPretraining(backbone=backbone, lr=s.infill_pretrain_lr, warmup_steps=warmup)
    return LiftUpPretraining(backbone=backbone, lr=s.liftup_pretrain_lr, warmup_steps=warmup)


def build_datamodule(
    stage: str, data: Path, s: AblationSizes, fraction: float = 1.0, seed: int = 0, pretrain: bool = False
):
    """The DataModule of a run: pretraining on ``<data>/motion``; fine-tuning GraspPoseVAE on
    ``grasp_pose``, TemporalInfilling and LiftUp on ``grasp_motion`` (LiftUp on its frames)."""
    from graspgen.data import (
        FramesDataModule,
        GraspMotionDataModule,
        GraspPoseDataModule,
        MotionClipsDataModule,
    )

    if pretrain:
        cls = MotionClipsDataModule if stage == "infilling" else FramesDataModule
        return cls(str(data / "motion"), batch_size=s.pretrain_batch_size)
    if stage == "grasp_pose":
        return GraspPoseDataModule(str(data / "grasp_pose"), s.batch_size, train_fraction=fraction, fraction_seed=seed)
    if stage == "infilling":
        return GraspMotionDataModule(
            str(data / "grasp_motion"), s.batch_size, train_fraction=fraction, fraction_seed=seed
        )
    return FramesDataModule(str(data / "grasp_motion"), s.batch_size, train_fraction=fraction, fraction_seed=seed)


# ---------------------------------------------------------------------------------------------
# one run


def _finite(value) -> float | None:
    v = float(value)
    return v if math.isfinite(v) else None


def _quiet() -> None:
    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    logging.getLogger("lightning.fabric").setLevel(logging.ERROR)
    logging.getLogger("graspgen.data.datamodules").setLevel(logging.ERROR)
    warnings.filterwarnings("ignore", module="lightning")
    warnings.filterwarnings(
        "ignore", message=".*(LeafSpec|logging interval|does not have many workers|num_workers|GPU available).*"
    )


def _trainer(s: AblationSizes, steps: int, callbacks=(), val_every: int | None = None):
    import lightning as L
    import torch

    return L.Trainer(
        max_steps=steps, accelerator="gpu" if torch.cuda.is_available() else "cpu", devices=1, logger=False,
        enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0,
        val_check_interval=val_every or steps, check_val_every_n_epoch=None, limit_val_batches=s.val_batches,
        limit_test_batches=s.test_batches if s.test_batches else 1.0, gradient_clip_val=1.0,
        log_every_n_steps=max(1, min(50, steps // 4)), callbacks=list(callbacks), inference_mode=False,
    )  # fmt: skip


def _curve_callback():
    """A Lightning callback that keeps the ``val/*`` metrics after every validation (in
    ``.points``; Lightning is imported only when a run starts)."""
    from lightning.pytorch.callbacks import Callback

    class Curve(Callback):
        def __init__(self) -> None:
            self.points: list[dict] = []

        def on_validation_end(self, trainer, pl_module) -> None:
            if trainer.sanity_checking:
                return
            point = {"step": int(trainer.global_step)}
            for k, v in trainer.callback_metrics.items():
                if k.startswith("val/"):
                    point[k] = _finite(v)
            if self.points and self.points[-1]["step"] == point["step"]:
                self.points[-1] = point  # the end-of-fit validation at the last interval
            else:
                self.points.append(point)

    return Curve()


def _param_shapes(module) -> dict[str, list[int]]:
    return {k: list(v.shape) for k, v in module.state_dict().items()}


def _split_sizes(dm) -> dict[str, int]:
    dm.setup()
    return {k: len(v) for k, v in dm.datasets.items()}


def execute_run(spec: RunSpec, s: AblationSizes, data: Path, out: Path, fingerprint: str) -> dict:
    """Run ``spec`` and write ``<out>/runs/<name>.json`` (and, for a pretraining, its
    checkpoint ``<out>/pretrain/<stage>.ckpt``); returns what it wrote."""
    import lightning as L
    import torch

    _quiet()
    start = time.perf_counter()
    L.seed_everything(spec.seed, verbose=False)
    record: dict = {"name": spec.name, "spec": spec.as_dict(), "fingerprint": fingerprint, "sizes": s.as_dict(),
                    "data": str(data), "torch_threads": torch.get_num_threads()}  # fmt: skip
    if spec.kind == "pretrain":
        module = build_pretraining(spec.stage, s)
        dm = build_datamodule(spec.stage, data, s, pretrain=True)
        steps = s.pretrain_steps(spec.stage)
        trainer = _trainer(s, steps)
        trainer.fit(module, datamodule=dm)
        val = trainer.validate(module, datamodule=dm, verbose=False)
        ckpt = out / "pretrain" / f"{spec.stage}.ckpt"
        with atomic_path(ckpt) as tmp:
            trainer.save_checkpoint(tmp, weights_only=True)
        record.update(
            task=PRETRAINING_CLASSES[spec.stage], steps=steps, checkpoint=str(ckpt), split_sizes=_split_sizes(dm),
            val={k: _finite(v) for k, v in (val[0] if val else {}).items()}, backbone=dict(module.backbone.config),
            backbone_shapes=_param_shapes(module.backbone),
        )  # fmt: skip
    else:
        ckpt = str(out / "pretrain" / f"{spec.stage}.ckpt") if spec.init == "pretrained" else None
        dm = build_datamodule(spec.stage, data, s, spec.fraction, spec.seed)
        module = build_stage(spec.stage, s, backbone_ckpt=ckpt, loss=spec.loss, train_size=_split_sizes(dm)["train"])
        steps = s.steps(spec.stage)
        curve = _curve_callback()
        trainer = _trainer(s, steps, callbacks=[curve], val_every=max(1, steps // max(1, s.val_points)))
        trainer.validate(module, datamodule=dm, verbose=False)  # the curve's step-0 point
        trainer.fit(module, datamodule=dm)
        if not curve.points or curve.points[-1]["step"] != trainer.global_step:
            trainer.validate(module, datamodule=dm, verbose=False)  # the curve's last point: the tested model
        test = trainer.test(module, datamodule=dm, verbose=False)
        metrics = {k: _finite(v) for k, v in (test[0] if test else {}).items()}
        if spec.stage == "grasp_pose":
            metrics.update(_grasp_pose_harness(module, data, s, spec.seed))
        record.update(
            stage_class=STAGE_CLASSES[spec.stage], steps=steps, backbone_ckpt=ckpt, split_sizes=_split_sizes(dm),
            hparams={k: v for k, v in dict(module.hparams).items()}, param_shapes=_param_shapes(module),
            curve=curve.points, val_metric=VAL_METRIC[spec.stage], test=metrics,
        )  # fmt: skip
    record["seconds"] = round(time.perf_counter() - start, 2)
    record["finished"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    write_json_atomic(out / "runs" / f"{spec.name}.json", record)
    return record


def _grasp_pose_harness(vae, data: Path, s: AblationSizes, seed: int) -> dict:
    """APD (m), contact ratio (%) and penetration (cm) of K prior samples per test grasp, from
    :func:`graspgen.evaluate.harness.evaluate_grasp_pose` (the ``graspgen evaluate`` table)."""
    from graspgen.evaluate.harness import EvaluationSettings, evaluate_grasp_pose

    settings = EvaluationSettings(num_samples=s.pose_eval_samples, seed=seed, limit=s.pose_eval_conditions,
                                  device=str(next(vae.parameters()).device), progress=False)  # fmt: skip
    table = evaluate_grasp_pose(vae.eval(), data / "grasp_pose", settings)
    row = next(r for r in table["rows"] if r["method"] == "GraspPoseVAE" and r["object"] == "overall")
    gt = next(r for r in table["rows"] if r["method"] == "ground truth" and r["object"] == "overall")
    return {
        "harness/apd": row["apd"], "harness/contact_ratio_pct": row["contact_ratio_pct"],
        "harness/penetration_cm": row["penetration_cm"], "harness/conditions": row["conditions"],
        "harness/gt_contact_ratio_pct": gt["contact_ratio_pct"], "harness/gt_penetration_cm": gt["penetration_cm"],
    }  # fmt: skip


def _worker_init(threads: int) -> None:
    os.environ["OMP_NUM_THREADS"] = str(threads)
    os.environ.setdefault("MPLBACKEND", "Agg")
    import torch

    torch.set_num_threads(threads)
    _quiet()


def _worker(spec: RunSpec, s: AblationSizes, data: str, out: str, fingerprint: str) -> dict:
    return execute_run(spec, s, Path(data), Path(out), fingerprint)


# ---------------------------------------------------------------------------------------------
# the whole ablation


def _fingerprint(spec: RunSpec, s: AblationSizes, data: Path) -> str:
    return f"{s.fingerprint(spec.stage, pretrain=spec.kind == 'pretrain')}:{data.resolve()}"


def _load_finished(path: Path, fingerprint: str) -> dict | None:
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return record if record.get("fingerprint") == fingerprint else None


def headline(record: dict) -> str:
    """The run's one-line result for the progress output."""
    if record["spec"]["kind"] == "pretrain":
        val = record.get("val", {})
        return f"val/loss {val.get('val/loss') or float('nan'):.4f}"
    t = record["test"]
    key = "test/recon_ade" if record["spec"]["stage"] == "grasp_pose" else "test/ade"
    value = t.get(key)
    return f"{key} {value * 100:.2f} cm" if value is not None else f"{key} n/a"


def data_summary(root: Path) -> dict:
    """Counts of the caches under ``root`` (from their manifests), and a line of text."""
    info: dict = {}
    for kind in ("motion", "grasp_pose", "grasp_motion"):
        try:
            manifest = json.loads((root / kind / "manifest.json").read_text())
        except (OSError, ValueError):
            continue
        extra = manifest.get("extra", {})
        info[kind] = {"frames": manifest.get("num_frames"), "sequences": extra.get("sequences"),
                      "objects": extra.get("objects"), "accepted": extra.get("accepted"),
                      "size_config": extra.get("size_config")}  # fmt: skip
    m, g = info.get("motion", {}), info.get("grasp_pose", {})
    clips = info.get("grasp_motion", {})
    info["text"] = (
        f"motion {m.get('sequences')} sequences / {m.get('frames')} frames; "
        f"grasp_pose {g.get('accepted')} grasps of {g.get('objects')} objects; "
        f"grasp_motion {clips.get('accepted')} clips / {clips.get('frames')} frames"
    )
    return info


def machine_description(jobs: int, threads: int) -> str:
    import torch

    cpu = platform.processor() or platform.machine()
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    return (
        f"{platform.node()} ({platform.system()} {cpu}, {os.cpu_count()} CPUs, {gpu}); "
        f"{jobs} job(s) × {threads} torch thread(s)"
    )


def run_ablation(
    out: str | os.PathLike = "ablation",
    sizes: AblationSizes | None = None,
    data: str | os.PathLike | None = None,
    threads: int | None = None,
    progress: bool = True,
    command: str | None = None,
) -> dict:
    """Run (or resume) the ablation into ``out`` and write the report; returns the report dict
    (also ``<out>/results.json``).

    Args:
        out: output folder (``runs/``, ``pretrain/``, ``results.md``, ``results.json``, ``val_curves.png``).
        sizes: the preset (default ``medium``).
        data: a synthetic cache root; default ``<out>/data``, built at ``sizes.data_size`` when it is
            not finished there (an existing build is reused as it is).
        threads: torch threads per run (default: the CPUs divided among ``sizes.jobs``).
        progress: print one line per run and the synthetic build's progress bar.
        command: the command line to record in the report.
    """
    import torch

    from graspgen.synthetic import build_synthetic

    s = sizes or AblationSizes()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    root = Path(data) if data is not None else out / "data"
    jobs = max(1, int(s.jobs))
    threads = threads or max(1, (os.cpu_count() or 1) // jobs)
    t0 = time.perf_counter()
    say = print if progress else (lambda *a, **k: None)

    say(
        f"[ablate] synthetic data at {root} (built at size {s.data_size!r}, seed 0, where not finished; "
        "a finished build is reused)"
    )
    build_synthetic(root, size=s.data_size, seed=0, progress=progress)
    build_s = time.perf_counter() - t0
    data_info = data_summary(root)
    say(f"[ablate] data: {data_info['text']}")

    plan = plan_runs(s)
    fingerprints = {spec.name: _fingerprint(spec, s, root) for spec in plan}
    done: dict[str, dict] = {}
    for spec in plan:
        rec = _load_finished(out / "runs" / f"{spec.name}.json", fingerprints[spec.name])
        if rec is not None and (spec.kind != "pretrain" or Path(rec.get("checkpoint", "")).is_file()):
            done[spec.name] = rec
    # a redone pretraining makes its pretrained fine-tunes stale
    for spec in plan:
        if spec.needs and spec.name in done and spec.needs not in done:
            del done[spec.name]
    pending = [spec for spec in plan if spec.name not in done]
    skipped = len(plan) - len(pending)
    say(f"[ablate] {len(plan)} runs planned, {skipped} already finished (skipped), {len(pending)} to run; "
        f"{jobs} job(s) × {threads} thread(s)")  # fmt: skip

    failures: dict[str, str] = {}
    run_start = time.perf_counter()
    finished_now: list[float] = []

    def report_line(record: dict) -> None:
        finished_now.append(record["seconds"])
        left = len(pending) - len(finished_now) - len(failures)
        elapsed = time.perf_counter() - run_start
        eta = elapsed / len(finished_now) * left if finished_now else float("nan")
        say(f"[{len(done)}/{len(plan)}] {record['name']:<40} {record['seconds']:7.1f} s  {headline(record):<28} "
            f"ETA {eta / 60:5.1f} min")  # fmt: skip

    def fail(spec: RunSpec, error: BaseException) -> None:
        failures[spec.name] = f"{type(error).__name__}: {error}"
        say(f"[ablate] {spec.name} FAILED: {failures[spec.name]}")
        if len(failures) == 1:  # the whole traceback once (a worker's is chained as the cause)
            print("".join(traceback.format_exception(error)), file=sys.stderr)

    def runnable(spec: RunSpec) -> bool:
        return spec.needs is None or spec.needs in done

    def blocked(spec: RunSpec) -> bool:
        return spec.needs is not None and spec.needs in failures

    queue = list(pending)
    if jobs == 1:
        saved_threads = torch.get_num_threads()
        torch.set_num_threads(threads)
        try:
            for spec in queue:
                if blocked(spec):
                    failures[spec.name] = f"its pretraining {spec.needs} failed"
                    continue
                try:
                    done[spec.name] = rec = execute_run(spec, s, root, out, fingerprints[spec.name])
                    report_line(rec)
                except Exception as e:  # noqa: BLE001 - one failed run must not stop the others
                    fail(spec, e)
        finally:
            torch.set_num_threads(saved_threads)
    else:
        import multiprocessing as mp

        with ProcessPoolExecutor(
            max_workers=jobs, mp_context=mp.get_context("spawn"), initializer=_worker_init, initargs=(threads,)
        ) as pool:
            running: dict[Future, RunSpec] = {}
            while queue or running:
                for spec in [q for q in queue if blocked(q)]:
                    queue.remove(spec)
                    failures[spec.name] = f"its pretraining {spec.needs} failed"
                while len(running) < jobs:
                    spec = next((q for q in queue if runnable(q)), None)
                    if spec is None:
                        break
                    queue.remove(spec)
                    running[pool.submit(_worker, spec, s, str(root), str(out), fingerprints[spec.name])] = spec
                if not running:
                    break
                finished, _ = wait(list(running), return_when=FIRST_COMPLETED)
                for future in finished:
                    spec = running.pop(future)
                    try:
                        done[spec.name] = rec = future.result()
                        report_line(rec)
                    except Exception as e:  # noqa: BLE001
                        fail(spec, e)

    wall = time.perf_counter() - t0
    meta = {
        "command": command or " ".join(["graspgen", "ablate", *sys.argv[1:]]),
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "machine": machine_description(jobs, threads),
        "wall_s": round(wall, 1),
        "data_build_s": round(build_s, 1),
        "runs_skipped": skipped,
        "runs_run": len(finished_now),
        "failures": failures,
        "data": str(root),
        "data_summary": data_info,
    }
    report = write_report(out, s, plan, done, meta)
    say(f"[ablate] done in {wall / 60:.1f} min: {out / 'results.md'}, {out / 'results.json'}, {out / 'val_curves.png'}"
        + (f"; {len(failures)} run(s) failed" if failures else ""))  # fmt: skip
    return report
