"""What each bundled training config costs: seconds per optimiser step, steps per epoch, total time.

For every *synthetic* config in ``graspgen/configs`` (the reference-sized ones and their
``*_cpu`` twins) this builds the model and the DataModule the config describes (``class_path`` +
``init_args``, instantiated recursively, as LightningCLI does), runs a few optimiser steps under
a Lightning ``Trainer`` with the config's precision and gradient clipping (forward + backward +
optimiser step, timed from ``on_train_batch_start`` to ``on_train_batch_end``; one warm-up step,
then the median of ``--steps``), and reads the steps per epoch from the DataModule's train
dataloader on the ``small`` synthetic build (``demo_train_out/data`` when it is there, else a fresh
``small`` build in a temporary folder). The ``medium`` build is not built: its steps per epoch
are estimated from ``docs/synthetic.md``'s sizes (10× the small build's motions, 6× its grasp
attempts). Validation is not timed.

A ``*_pretrained`` config holds the same model and batch as its from-scratch twin (only the
learning rate and ``backbone_ckpt`` differ), so it reuses that measurement. The ``*_amass`` /
``*_grab`` configs hold the same models as their synthetic twins: they cost the same per step
(their steps per epoch depend on the licensed data) and are not timed.

Run: ``.venv/bin/python benchmarks/bench_configs.py [--device cpu|cuda] [--steps 3] [--threads 1]
[--only PATTERN ...]`` (≈ 20 min on a loaded 2-core CPU, most of it the reference-sized configs).
"""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import importlib
import io
import logging
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path

import torch
import yaml

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "graspgen" / "configs"
# medium / small sizes of the synthetic build (docs/synthetic.md): motions 1200 / 120, grasp attempts 2112 / 352
MEDIUM_SCALE = {"motion": 10.0, "grasp": 6.0}
IGNORED_FOR_COST = ("lr", "backbone_ckpt", "freeze_backbone")


def instantiate(spec):
    """``{class_path, init_args}`` (nested) -> the object, as LightningCLI builds it."""
    if isinstance(spec, dict) and "class_path" in spec:
        module, _, name = spec["class_path"].rpartition(".")
        cls = getattr(importlib.import_module(module), name)
        return cls(**{k: instantiate(v) for k, v in (spec.get("init_args") or {}).items()})
    if isinstance(spec, dict):
        return {k: instantiate(v) for k, v in spec.items()}
    return spec


def synthetic_configs(patterns: list[str]) -> list[Path]:
    paths = sorted(CONFIGS.glob("*_synthetic*.yaml"))
    if patterns:
        paths = [p for p in paths if any(fnmatch.fnmatch(p.stem, pat) for pat in patterns)]
    return paths


def data_spec(config: dict, root: Path) -> dict:
    """The config's DataModule spec with ``cache/synthetic`` moved to ``root``."""
    spec = yaml.safe_load(yaml.safe_dump(config["data"]))
    cache = spec["init_args"]["cache_dir"]
    assert cache.startswith("cache/synthetic"), cache
    spec["init_args"]["cache_dir"] = str(root) + cache[len("cache/synthetic") :]
    spec["init_args"]["num_workers"] = 0
    return spec


def cost_key(config: dict) -> str:
    model = yaml.safe_load(yaml.safe_dump(config["model"]))
    for key in IGNORED_FOR_COST:
        model["init_args"].pop(key, None)
    trainer = {k: config["trainer"].get(k) for k in ("precision", "gradient_clip_val")}
    return yaml.safe_dump([model, config["data"], trainer], sort_keys=True)


def time_steps(config: dict, root: Path, device: str, steps: int) -> float:
    """Median seconds of one optimiser step (after one warm-up step)."""
    import lightning as L

    times: list[float] = []
    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)

    class StepTimer(L.Callback):
        def on_train_batch_start(self, trainer, module, batch, batch_idx):
            sync()
            self.start = time.perf_counter()

        def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
            sync()
            times.append(time.perf_counter() - self.start)

    L.seed_everything(0, verbose=False)
    model_spec = yaml.safe_load(yaml.safe_dump(config["model"]))
    model_spec["init_args"].pop("backbone_ckpt", None)  # same model; the pretraining run need not exist
    model = instantiate(model_spec)
    datamodule = instantiate(data_spec(config, root))
    t = config["trainer"]
    with contextlib.redirect_stdout(io.StringIO()):  # stray prints of Lightning's
        trainer = L.Trainer(
            max_steps=steps + 1, accelerator=device, devices=1, precision=t.get("precision", "32-true"),
            gradient_clip_val=t.get("gradient_clip_val"), logger=False, enable_checkpointing=False,
            enable_progress_bar=False, enable_model_summary=False, limit_val_batches=0, num_sanity_val_steps=0,
            callbacks=[StepTimer()],
        )  # fmt: skip
        trainer.fit(model, datamodule=datamodule)
    return statistics.median(times[1:])


def steps_per_epoch(config: dict, root: Path) -> int:
    datamodule = instantiate(data_spec(config, root))
    datamodule.setup("fit")
    return len(datamodule.train_dataloader())


def medium_scale(config: dict) -> float:
    cache = config["data"]["init_args"]["cache_dir"].rstrip("/")
    return (
        MEDIUM_SCALE["grasp"]
        if cache.endswith(("grasp_motion", "grasp_pose")) or "Grasp" in config["data"]["class_path"]
        else MEDIUM_SCALE["motion"]
    )


def fmt_time(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    parser.add_argument("--steps", type=int, default=3, help="timed steps per config (after 1 warm-up step)")
    # 1 thread: on a shared, loaded 2-core machine 2 threads contend and run up to 30x slower
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--data", default=str(REPO / "demo_train_out" / "data"), help="a small synthetic build (built if missing)"
    )
    parser.add_argument("--only", nargs="*", default=[], help="config name patterns, e.g. '*_cpu'")
    args = parser.parse_args()
    if args.steps < 3:
        parser.error("--steps must be at least 3")
    torch.set_num_threads(args.threads)
    import lightning  # noqa: F401  (configures its loggers on import: quieten them after)

    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        logging.getLogger(name).setLevel(logging.ERROR)
    warnings.filterwarnings("ignore")

    root = Path(args.data)
    tmp = None
    if not (root / "motion").is_dir() or not (root / "grasp_motion").is_dir():
        from graspgen.synthetic import build_synthetic

        tmp = tempfile.TemporaryDirectory()
        root = Path(tmp.name) / "small"
        print(f"building the small synthetic data at {root} ...")
        build_synthetic(root, size="small", seed=0, progress=False)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"torch {torch.__version__}, device {args.device}, {torch.get_num_threads()} threads, "
        f"load average {load:.1f} ({os.cpu_count()} CPUs), median of {args.steps} steps after 1 warm-up; data {root}"
    )

    header = (
        f"{'config':44s} {'batch':>5s} {'s/step':>7s} {'steps/ep small':>14s} {'medium≈':>8s} "
        f"{'epochs / steps':>16s} {'total small':>11s} {'total medium':>12s}"
    )
    print(header)
    print("-" * len(header))
    measured: dict[str, float] = {}
    for path in synthetic_configs(args.only):
        config = yaml.safe_load(path.read_text())
        key = cost_key(config)
        reused = key in measured
        if not reused:
            measured[key] = time_steps(config, root, args.device, args.steps)
        per_step = measured[key]
        small = steps_per_epoch(config, root)
        medium = round(small * medium_scale(config))
        t = config["trainer"]
        max_steps = t.get("max_steps") or -1
        if max_steps > 0:
            budget, total_small, total_medium = f"{max_steps} steps", per_step * max_steps, per_step * max_steps
        else:
            epochs = t.get("max_epochs") or 1000
            budget, total_small, total_medium = (
                f"{epochs} epochs",
                per_step * epochs * small,
                per_step * epochs * medium,
            )
        note = " (= scratch)" if reused else ""
        print(
            f"{path.stem:44s} {config['data']['init_args'].get('batch_size', '?'):>5} {per_step:7.3f} {small:14d} "
            f"{medium:8d} {budget:>16s} {fmt_time(total_small):>11s} {fmt_time(total_medium):>12s}{note}",
            flush=True,
        )
    print(
        "*_amass / *_grab configs: the same models and batches as their synthetic twins (same s/step); "
        "their steps per epoch depend on the licensed data."
    )
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
