"""`graspgen fit` then `graspgen test` of every pretraining config on the tiny cache."""

from pathlib import Path

import pytest
import torch
import yaml

from graspgen.cli.main import main
from graspgen.nn.pretrained import read_backbone_state

CONFIGS = Path(__file__).resolve().parents[2] / "examples" / "configs"
TASKS = ("masked_marker", "motion_denoising", "liftup")

TINY = {
    "masked_marker": [
        "--model.init_args.backbone.init_args.dim",
        "16",
        "--model.init_args.backbone.init_args.depth",
        "1",
        "--model.init_args.backbone.init_args.num_heads",
        "2",
    ],
    "motion_denoising": [
        "--model.init_args.backbone.init_args.dim",
        "16",
        "--model.init_args.backbone.init_args.depth",
        "1",
        "--model.init_args.backbone.init_args.num_heads",
        "2",
    ],
    "liftup": [
        "--model.init_args.backbone.init_args.dim",
        "16",
        "--model.init_args.backbone.init_args.depth",
        "1",
        "--model.init_args.backbone.init_args.num_heads",
        "2",
        "--model.init_args.backbone.init_args.decoder_depth",
        "1",
    ],
}


def common_args(config: Path, cache: str, out: Path) -> list[str]:
    return [
        "--config",
        str(config),
        "--data.init_args.cache_dir",
        cache,
        "--data.init_args.batch_size",
        "4",
        "--trainer.default_root_dir",
        str(out),
        "--trainer.accelerator",
        "cpu",
        "--trainer.enable_progress_bar",
        "false",
        "--trainer.enable_model_summary",
        "false",
        "--trainer.limit_val_batches",
        "1",
        "--trainer.limit_test_batches",
        "1",
    ]


@pytest.mark.parametrize("variant", ["synthetic", "amass"])
@pytest.mark.parametrize("task", TASKS)
def test_configs_exist_and_name_their_classes(task, variant):
    config = yaml.safe_load((CONFIGS / f"pretrain_{task}_{variant}.yaml").read_text())
    assert config["model"]["class_path"].startswith("graspgen.pretrain.")
    assert config["data"]["class_path"] in ("graspgen.data.FramesDataModule", "graspgen.data.MotionClipsDataModule")
    assert config["model"]["init_args"]["backbone"]["class_path"].startswith("graspgen.nn.")


@pytest.mark.parametrize("variant", ["synthetic", "amass"])
@pytest.mark.parametrize("task", TASKS)
def test_configs_parse_with_the_cli(task, variant, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["fit", "--config", str(CONFIGS / f"pretrain_{task}_{variant}.yaml"), "--print_config"])
    assert exit_info.value.code in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["model"]["init_args"]["backbone"]["class_path"].startswith("graspgen.nn.")
    assert printed["checkpoint"]["monitor"] == "val/loss" and printed["checkpoint"]["save_last"] is True


@pytest.mark.parametrize("task", TASKS)
def test_fit_then_test_from_checkpoint(task, pretrain_cache_dir, tmp_path):
    config = CONFIGS / f"pretrain_{task}_synthetic.yaml"
    ckpt_dir = tmp_path / "ckpt"
    args = common_args(config, pretrain_cache_dir, tmp_path / "run") + TINY[task]
    main(
        [
            "fit",
            *args,
            "--checkpoint.dirpath",
            str(ckpt_dir),
            "--trainer.max_epochs",
            "1",
            "--trainer.limit_train_batches",
            "3",
            "--trainer.log_every_n_steps",
            "1",
        ]
    )
    last = ckpt_dir / "last.ckpt"
    assert last.is_file()
    assert list(ckpt_dir.glob("best-*.ckpt")), sorted(p.name for p in ckpt_dir.iterdir())
    checkpoint = torch.load(last, map_location="cpu", weights_only=True)
    assert 0 < checkpoint["global_step"] <= 3  # limit_train_batches 3 (fewer if the cache is tinier)
    assert read_backbone_state(last, "backbone.")
    # the checkpoint alone rebuilds the tiny model (backbone sizes are in its hyper-parameters)
    import importlib

    config = yaml.safe_load(config.read_text())
    module_name, _, cls_name = config["model"]["class_path"].rpartition(".")
    task_cls = getattr(importlib.import_module(module_name), cls_name)
    loaded = task_cls.load_from_checkpoint(last, weights_only=True)
    assert loaded.backbone.config["dim"] == 16 and loaded.backbone.config["depth"] == 1
    metrics = sorted(tmp_path.rglob("metrics.csv"))
    header = metrics[-1].read_text().splitlines()[0].split(",")
    assert "val/loss" in header and "train/loss_step" in header
    main(["test", *args, "--checkpoint.dirpath", str(ckpt_dir), "--ckpt_path", str(last)])
    metrics = sorted(tmp_path.rglob("metrics.csv"), key=lambda p: p.stat().st_mtime)
    assert "test/loss" in metrics[-1].read_text().splitlines()[0].split(",")


def test_ddp_two_cpu_processes(pretrain_cache_dir, tmp_path):
    """The same config under `--trainer.strategy ddp --trainer.devices 2` (gloo on CPU), with the
    two processes started by torchrun (as on a cluster; Lightning sees them as external)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(CONFIGS.parents[1])}
    ckpt_dir = tmp_path / "ckpt"
    args = (
        common_args(CONFIGS / "pretrain_liftup_synthetic.yaml", pretrain_cache_dir, tmp_path / "run") + TINY["liftup"]
    )
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
        "-m",
        "graspgen.cli.main",
        "fit",
        *args,
        "--checkpoint.dirpath",
        str(ckpt_dir),
        "--trainer.strategy",
        "ddp",
        "--trainer.devices",
        "2",
        "--trainer.max_epochs",
        "1",
        "--trainer.limit_train_batches",
        "3",
    ]
    result = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    log = result.stdout + result.stderr
    assert result.returncode == 0, log[-3000:]
    assert "distributed_backend=gloo" in log and "All distributed processes registered" in log
    assert "MEMBER: 2/2" in log
    checkpoint = torch.load(ckpt_dir / "last.ckpt", map_location="cpu", weights_only=True)
    assert checkpoint["global_step"] == 3
    assert any(k.startswith("backbone.") for k in checkpoint["state_dict"])
