"""``graspgen train-default``: build the shipped default pipeline from the built-in synthetic data.

The paper's recipe at one fixed scale, every step seeded and resumable:

1. the synthetic caches (``graspgen synth``; no licensed asset), and the marker → joint regressor;
2. pretraining on the synthetic **motion** cache — the VAE's refiner by masked-marker modelling
   and LiftUp by joints → markers (the stages listed in :attr:`DefaultRecipe.pretrain`);
3. fine-tuning of the three stages on the grasping caches (``grasp_pose``, ``grasp_motion``);
4. the pipeline bundle (``out/bundle/``) with a manifest of the recipe, the machine, the wall
   time, the evaluation on the synthetic test split and a sha256 of every file.

Every stage writes its finished checkpoint under ``out/checkpoints/`` and, while it trains, a
resume checkpoint every :attr:`DefaultRecipe.save_every` steps under ``out/work/``: a killed run
started again with the same command goes on from there. Progress (step, loss, seconds a step,
the ETA of the stage and of the whole run) goes to the terminal and to ``out/train.log``.

The stages are built by the ablation's builders (:func:`graspgen.ablation.runner.build_stage`),
so the default model and the ablation's pretrained runs are the same architecture and schedule
at other sizes. Lightning is imported here, never by the inference path.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import torch

from graspgen._files import atomic_path, atomic_write_json, atomic_write_text
from graspgen.ablation.sizes import SIZES, AblationSizes

__all__ = ["DefaultRecipe", "RECIPES", "train_default"]

PHASES = (
    ("pretrain", "grasp_pose"),
    ("pretrain", "liftup"),
    ("pretrain", "infilling"),
    ("finetune", "grasp_pose"),
    ("finetune", "infilling"),
    ("finetune", "liftup"),
)


@dataclass(frozen=True)
class DefaultRecipe:
    """Everything that decides the default model.

    Attributes:
        name: the preset (``cpu``: the shipped model, ≤ 2 h on 2 CPU cores; ``gpu``: larger
            models and more steps for one GPU; ``tiny``: the tests).
        sizes: model sizes, learning rates, batch sizes and steps of every stage
            (:class:`graspgen.ablation.sizes.AblationSizes`; ``sizes.data_size`` is the
            synthetic build).
        pretrain: the stages whose backbone is pretrained on the motion cache first.
        seed: seeds the data, the initialisation and the batches.
        threads: torch CPU threads (results repeat bit for bit for the same threads, torch and
            machine; ``0`` leaves torch's default). One by default: these small models gain little
            from a second thread, and two threads on a core another process also uses run ~10x
            slower (seen: 0.13 → 1.3 s a LiftUp pretraining step while a test suite ran).
        save_every: steps between resume checkpoints.
        eval_clips: test clips (and test grasps) in the bundle's evaluation (``0``: all).
        eval_num_samples: K of the evaluation's best-of-K rows.
        seconds_per_step: a guess of each phase's seconds a step on the reference machine, for
            the ETA of the phases not started yet.
    """

    name: str
    sizes: AblationSizes
    pretrain: tuple[str, ...] = ("grasp_pose", "liftup")
    seed: int = 0
    threads: int = 1
    save_every: int = 200
    eval_clips: int = 24
    eval_num_samples: int = 10
    seconds_per_step: dict = dataclasses.field(default_factory=dict, compare=False)

    def steps(self, phase: str, stage: str) -> int:
        if phase == "pretrain":
            return self.sizes.pretrain_steps(stage) if stage in self.pretrain else 0
        return self.sizes.steps(stage)

    def as_dict(self) -> dict:
        d = {k: v for k, v in dataclasses.asdict(self).items() if k not in ("sizes", "seconds_per_step")}
        d["pretrain"] = list(self.pretrain)
        d["sizes"] = {k: v for k, v in self.sizes.as_dict().items() if k not in ("jobs", "seeds", "fractions")}
        return json.loads(json.dumps(d))  # as it reads back from state.json (lists, not tuples)


_CPU = AblationSizes(
    name="default-cpu",
    data_size="medium",
    seeds=1,
    batch_size=16,
    pretrain_batch_size=32,
    val_batches=8,
    # GraspPoseVAE: the ablation's architecture, pretrained longer and fine-tuned 7.5x as long
    pose_pretrain_steps=2000,
    pose_steps=1500,
    pose_lr=2e-3,
    # TemporalInfilling: one block deeper, a higher peak learning rate (cosine) and 15x the steps
    infill_depth=3,
    infill_lr=1e-3,
    infill_steps=1200,
    # LiftUp: the demo's width and depth, pretrained and fine-tuned long
    liftup_dim=64,
    liftup_depth=3,
    liftup_pretrain_steps=3000,
    liftup_steps=3000,
    jobs=1,
)

RECIPES: dict[str, DefaultRecipe] = {
    "cpu": DefaultRecipe(
        name="cpu",
        sizes=_CPU,
        seconds_per_step={
            "pretrain/grasp_pose": 0.12,
            "pretrain/liftup": 0.12,
            "pretrain/infilling": 2.5,
            "finetune/grasp_pose": 0.45,
            "finetune/infilling": 1.0,
            "finetune/liftup": 0.06,
        },
    ),  # fmt: skip
    # What a GPU changes: the ablation's GPU sizes (wider, deeper models, batch 64), every
    # backbone pretrained, 4-7x the steps and the whole test split in the evaluation.
    "gpu": DefaultRecipe(
        name="gpu",
        sizes=dataclasses.replace(SIZES["gpu"], name="default-gpu", seeds=1),
        pretrain=("grasp_pose", "liftup", "infilling"),
        threads=0,
        save_every=1000,
        eval_clips=0,
    ),
    "tiny": DefaultRecipe(
        name="tiny",
        sizes=dataclasses.replace(SIZES["tiny"], name="default-tiny"),
        save_every=2,
        eval_clips=1,
        eval_num_samples=2,
    ),
}


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=10
        )
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _machine() -> dict:
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    return {
        "host": platform.node(),
        "system": f"{platform.system()} {platform.machine()}",
        "cpus": os.cpu_count(),
        "gpu": gpu,
        "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(),
        "torch": torch.__version__,
    }


def _fmt(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 3600:d}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


class _Log:
    """Lines to the terminal and appended to ``out/train.log`` (flushed at once, for ``tail -f``)."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __call__(self, line: str) -> None:
        stamped = f"{time.strftime('%H:%M:%S')} {line}"
        print(stamped, flush=True)
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(stamped + "\n")


class _State:
    """``out/state.json``: the recipe it was started with and the wall time of every phase
    (summed over resumed runs)."""

    def __init__(self, path: Path, recipe: DefaultRecipe) -> None:
        self.path = path
        self.data = json.loads(path.read_text()) if path.is_file() else {}
        started = self.data.get("recipe")
        now = recipe.as_dict()
        if started is not None and started != now:
            changed = sorted(k for k in set(started) | set(now) if started.get(k) != now.get(k))
            raise ValueError(
                f"{path}: this folder was started with another recipe (differs in {', '.join(changed)}); "
                "use a new --out folder or the same settings"
            )
        self.data["recipe"] = recipe.as_dict()
        self.data.setdefault("seconds", {})
        self.data.setdefault("git_commit_at_start", _git_commit())  # the code that trains, not the one that resumes
        self.save()

    def add_seconds(self, key: str, seconds: float) -> None:
        self.data["seconds"][key] = round(self.data["seconds"].get(key, 0.0) + seconds, 1)
        self.save()

    def save(self) -> None:
        atomic_write_json(self.path, self.data)


def _progress_callback(log: _Log, label: str, total: int, remaining_after: float, every: int):
    from lightning.pytorch.callbacks import Callback

    class Progress(Callback):
        def __init__(self) -> None:
            self.t0 = time.perf_counter()
            self.first_step: int | None = None

        def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
            step = trainer.global_step
            if self.first_step is None:
                self.first_step, self.t0 = step, time.perf_counter()
                return
            if step % every and step != total:
                return
            rate = (time.perf_counter() - self.t0) / max(1, step - self.first_step)
            loss = outputs["loss"] if isinstance(outputs, dict) else outputs
            loss = float(loss) if loss is not None else math.nan
            left = rate * (total - step)
            log(f"{label}: step {step}/{total}  loss {loss:.4f}  {rate:.2f} s/step  "
                f"ETA stage {_fmt(left)}  ETA all {_fmt(left + remaining_after)}")  # fmt: skip

    return Progress()


def _fit(recipe, phase, stage, module, datamodule, steps, out: Path, log: _Log, remaining_after: float, state):
    """Train ``module`` for ``steps`` steps, resuming from ``out/work/<phase>-<stage>/last.ckpt``."""
    import lightning as L
    from lightning.pytorch.callbacks import ModelCheckpoint

    work = out / "work" / f"{phase}-{stage}"
    last = work / "last.ckpt"
    resume = str(last) if last.is_file() else None
    if resume:
        log(f"{phase} {stage}: resuming from {last}")
    saver = ModelCheckpoint(dirpath=str(work), save_last=True, save_top_k=0, every_n_train_steps=recipe.save_every)
    trainer = L.Trainer(
        max_steps=steps, accelerator="gpu" if torch.cuda.is_available() else "cpu", devices=1, logger=False,
        enable_progress_bar=False, enable_model_summary=False, num_sanity_val_steps=0, limit_val_batches=0,
        gradient_clip_val=1.0, inference_mode=False,
        callbacks=[saver, _progress_callback(log, f"{phase} {stage}", steps, remaining_after,
                                             every=max(1, min(50, steps // 20)))],
    )  # fmt: skip
    t0 = time.perf_counter()
    # Lightning's own resume file (this run's, with the optimiser state) is trusted: it is ours
    resume_args = {"ckpt_path": resume, "weights_only": False} if resume else {}
    trainer.fit(module, datamodule=datamodule, **resume_args)
    state.add_seconds(f"{phase}/{stage}", time.perf_counter() - t0)
    val = L.Trainer(
        accelerator="gpu" if torch.cuda.is_available() else "cpu", devices=1, logger=False, enable_progress_bar=False,
        enable_model_summary=False, limit_val_batches=recipe.sizes.val_batches, inference_mode=False,
    ).validate(module, datamodule=datamodule, verbose=False)  # fmt: skip
    return trainer, {k: float(v) for k, v in (val[0] if val else {}).items()}


def _remaining(recipe: DefaultRecipe, out: Path, after: int) -> float:
    """The ETA of the phases after index ``after`` not finished yet, from the recipe's guesses."""
    left = 0.0
    for phase, stage in PHASES[after + 1 :]:
        if not _phase_file(out, phase, stage).is_file():
            left += recipe.steps(phase, stage) * recipe.seconds_per_step.get(f"{phase}/{stage}", 0.5)
    return left


def _phase_file(out: Path, phase: str, stage: str) -> Path:
    return out / ("pretrain" if phase == "pretrain" else "checkpoints") / f"{stage}.ckpt"


def train_default(
    out: str | os.PathLike,
    recipe: DefaultRecipe | str = "cpu",
    data: str | os.PathLike | None = None,
    progress: bool = True,
) -> Path:
    """Train the default pipeline into ``out`` and return its bundle folder ``out/bundle``.

    Args:
        recipe: a :class:`DefaultRecipe` or the name of one in :data:`RECIPES`.
        data: an existing synthetic build of ``recipe.sizes.data_size`` with this seed (else it
            is built under ``out/data``).
        progress: progress bars while the data is built.

    Raises:
        ValueError: ``out`` was started with another recipe.
    """
    if isinstance(recipe, str):
        if recipe not in RECIPES:
            raise ValueError(f"unknown recipe {recipe!r}; expected one of {sorted(RECIPES)}")
        recipe = RECIPES[recipe]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    threads = torch.get_num_threads()
    if recipe.threads:
        torch.set_num_threads(recipe.threads)
    try:
        return _train(out, recipe, data, progress)
    finally:
        torch.set_num_threads(threads)


def _train(out: Path, recipe: DefaultRecipe, data, progress: bool) -> Path:
    from graspgen.ablation.runner import _quiet, build_datamodule, build_pretraining, build_stage
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling, load_stage_checkpoint, save_stage_checkpoint

    log = _Log(out / "train.log")
    state = _State(out / "state.json", recipe)
    _quiet()
    t_start = time.perf_counter()
    log(f"train-default: recipe {recipe.name!r}, seed {recipe.seed}, {torch.get_num_threads()} torch thread(s), "
        f"{'GPU ' + torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'CPU'} -> {out}")  # fmt: skip

    data_dir = Path(data) if data is not None else out / "data"
    if data is None:
        from graspgen.synthetic import build_synthetic

        log(f"data: synthetic build {recipe.sizes.data_size!r} -> {data_dir}")
        t0 = time.perf_counter()
        build_synthetic(data_dir, size=recipe.sizes.data_size, seed=recipe.seed, progress=progress)
        state.add_seconds("data", time.perf_counter() - t0)
    from graspgen.data.regressor import JointRegressor, fit_and_save_regressor

    try:
        regressor = JointRegressor.load(data_dir / "motion")
    except Exception:
        regressor = fit_and_save_regressor(data_dir / "motion")

    classes = {"grasp_pose": GraspPoseVAE, "infilling": TemporalInfilling, "liftup": LiftUp}
    stages, validation = {}, state.data.setdefault("validation", {})
    for index, (phase, stage) in enumerate(PHASES):
        steps = recipe.steps(phase, stage)
        target = _phase_file(out, phase, stage)
        if steps == 0:
            continue
        if target.is_file():
            log(f"{phase} {stage}: done ({target})")
            if phase == "finetune":
                stages[stage] = load_stage_checkpoint(classes[stage], target)
            continue
        import lightning as L

        L.seed_everything(recipe.seed, verbose=False)
        if phase == "pretrain":
            module = build_pretraining(stage, recipe.sizes)
            dm = build_datamodule(stage, data_dir, recipe.sizes, pretrain=True)
        else:
            dm = build_datamodule(stage, data_dir, recipe.sizes, seed=recipe.seed)
            dm.setup()
            pretrained = _phase_file(out, "pretrain", stage)
            module = build_stage(
                stage, recipe.sizes, backbone_ckpt=str(pretrained) if stage in recipe.pretrain else None,
                train_size=len(dm.datasets["train"]),
            )  # fmt: skip
        log(f"{phase} {stage}: {steps} steps")
        trainer, val = _fit(recipe, phase, stage, module, dm, steps, out, log, _remaining(recipe, out, index), state)
        validation[f"{phase}/{stage}"] = val
        state.save()
        with atomic_path(target) as tmp:
            if phase == "pretrain":
                trainer.save_checkpoint(tmp, weights_only=True)
            else:
                save_stage_checkpoint(module.cpu().eval(), tmp)
        if phase == "finetune":
            stages[stage] = module.cpu().eval()
        shutil.rmtree(out / "work" / f"{phase}-{stage}", ignore_errors=True)
        log(f"{phase} {stage}: finished, val {', '.join(f'{k} {v:.4f}' for k, v in sorted(val.items())[:4])}")

    bundle = _write_bundle(out, recipe, data_dir, stages, regressor, state, log)
    log(f"train-default: bundle {bundle} ({_fmt(time.perf_counter() - t_start)} this run)")
    return bundle


def _write_bundle(out: Path, recipe: DefaultRecipe, data_dir: Path, stages: dict, regressor, state, log) -> Path:
    """The pipeline bundle, its evaluation on the test split and the manifest's ``default_model``."""
    from graspgen.body.regressor import MarkerToJoints
    from graspgen.data.cache import MotionCache
    from graspgen.metrics.plausibility import BodyReference
    from graspgen.pipeline.bundle import sha256_files
    from graspgen.pipeline.pipeline import GraspPipeline
    from graspgen.pipeline.placement import standing_body_of

    bundle = out / "bundle"
    reference = BodyReference.from_motion_cache(
        data_dir / "motion", grasp_motion_dir=data_dir / "grasp_motion", grasp_pose_dir=data_dir / "grasp_pose"
    )
    pipeline = GraspPipeline(
        stages["grasp_pose"], stages["infilling"], stages["liftup"], MarkerToJoints(regressor.weights),
        reference=reference, standing_body=standing_body_of(MotionCache.open(data_dir / "grasp_motion")),
    ).eval()  # fmt: skip
    evaluation_file = out / "eval" / "results.json"
    if not evaluation_file.is_file():
        log(f"evaluation: {recipe.eval_clips or 'all'} test items per table, K = {recipe.eval_num_samples}")
        t0 = time.perf_counter()
        _evaluate(out, recipe, data_dir)
        state.add_seconds("evaluation", time.perf_counter() - t0)
    results = json.loads(evaluation_file.read_text())
    seconds = state.data["seconds"]
    train_seconds = sum(v for k, v in seconds.items() if k.startswith(("pretrain/", "finetune/")))
    import graspgen

    default_model = {
        "recipe": recipe.as_dict(),
        "command": f"graspgen train-default --out DIR --recipe {recipe.name} --seed {recipe.seed}",
        "code": {"graspgen": graspgen.__version__, "git_commit": state.data.get("git_commit_at_start") or _git_commit(),
                 "bundle_written_at_commit": _git_commit()},
        "data": {"synthetic_size": recipe.sizes.data_size, "seed": recipe.seed, **_data_counts(data_dir)},
        "steps": {f"{p}/{s}": recipe.steps(p, s) for p, s in PHASES if recipe.steps(p, s)},
        "parameters": {name: sum(p.numel() for p in m.parameters()) for name, m in stages.items()},
        "wall_seconds": {**seconds, "training_total": round(train_seconds, 1)},
        "machine": _machine(),
        "validation": state.data.get("validation", {}),
        "evaluation": {"grasp_pose": results.get("grasp_pose"), "motion": results.get("motion"),
                       "settings": results.get("settings")},
        "licensed_data": False,
    }  # fmt: skip
    tmp = out / "bundle.partial"
    shutil.rmtree(tmp, ignore_errors=True)
    pipeline.save(
        tmp,
        training_data={"synthetic": recipe.sizes.data_size, "seed": recipe.seed, "licensed_data": False},
        settings={"recipe": recipe.name},
        extra={"default_model": default_model},
        hashes=True,
    )
    shutil.copy(out / "eval" / "results.md", tmp / "evaluation.md")
    # the hashes cover evaluation.md too: re-write the manifest with it in
    manifest = json.loads((tmp / "manifest.json").read_text())
    manifest["sha256"] = sha256_files(tmp, exclude=("manifest.json",))
    atomic_write_text(tmp / "manifest.json", json.dumps(manifest, indent=1))
    shutil.rmtree(bundle, ignore_errors=True)
    os.replace(tmp, bundle)
    return bundle


def _data_counts(data_dir: Path) -> dict:
    from graspgen.ablation.runner import data_summary

    try:
        return data_summary(data_dir)
    except Exception:  # a summary is a courtesy; the bundle does not depend on it
        return {}


def _evaluate(out: Path, recipe: DefaultRecipe, data_dir: Path) -> dict:
    from graspgen.evaluate import EvaluationInputs, EvaluationSettings, run_evaluation

    ckpts = out / "checkpoints"
    return run_evaluation(
        EvaluationInputs(
            data=str(data_dir), out=str(out / "eval"),
            pose_ckpt=str(ckpts / "grasp_pose.ckpt"), infill_ckpt=str(ckpts / "infilling.ckpt"),
            liftup_ckpt=str(ckpts / "liftup.ckpt"),
            settings=EvaluationSettings(num_samples=recipe.eval_num_samples, seed=recipe.seed,
                                        limit=recipe.eval_clips or None,
                                        device="cuda" if torch.cuda.is_available() else "cpu", progress=False),
        )
    )  # fmt: skip
