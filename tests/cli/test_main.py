import os
import subprocess
import sys
from pathlib import Path

import pytest

from graspgen.cli.main import LIGHTNING_COMMANDS, main
from graspgen.cli.tools import TOOLS

REPO = Path(__file__).resolve().parents[2]
TOY = ["--model", "tests.cli.toy.ToyRegression", "--data", "tests.cli.toy.ToyData"]
FAST = ["--trainer.max_epochs", "1", "--trainer.accelerator", "cpu", "--trainer.enable_progress_bar", "false",
        "--trainer.enable_model_summary", "false"]  # fmt: skip


def run_cli(*args, env=None):
    full_env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([sys.executable, "-m", "graspgen.cli.main", *args], capture_output=True, text=True, env=full_env)


def test_top_level_help_lists_every_command():
    result = run_cli("--help")
    assert result.returncode == 0, result.stderr
    for name in [*LIGHTNING_COMMANDS, *TOOLS]:
        assert f"  {name}" in result.stdout


def test_fit_help_runs_lightning_cli():
    result = run_cli("fit", "--help")
    assert result.returncode == 0, result.stderr
    assert "--trainer" in result.stdout and "--model" in result.stdout and "--checkpoint.monitor" in result.stdout


def test_unknown_command_fails_with_help(capsys):
    assert main(["frobnicate"]) == 2
    assert "unknown command 'frobnicate'" in capsys.readouterr().err


def test_fit_twice_in_same_folder_then_test_from_checkpoint(tmp_path):
    args = ["fit", *TOY, *FAST, "--trainer.default_root_dir", str(tmp_path)]
    main(args)
    main(args)  # a second run must not fail on the existing config.yaml
    logs = tmp_path / "lightning_logs" / "graspgen"
    assert (logs / "version_0" / "metrics.csv").is_file()  # default logger: CSV, no network
    ckpts = sorted(tmp_path.rglob("last.ckpt"))
    best = sorted(tmp_path.rglob("best-*.ckpt"))
    assert ckpts and best
    main(["test", *TOY, *FAST, "--ckpt_path", str(ckpts[-1]), "--trainer.default_root_dir", str(tmp_path)])


def test_wandb_logger_config_works_offline(tmp_path):
    cfg = REPO / "examples" / "configs" / "logger" / "wandb.yaml"
    result = run_cli(
        "fit", *TOY, *FAST, "--config", str(cfg), "--trainer.default_root_dir", str(tmp_path),
        "--trainer.logger.init_args.save_dir", str(tmp_path / "wandb_logs"),
        env={"WANDB_MODE": "offline", "WANDB_SILENT": "true"},
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert list((tmp_path / "wandb_logs").rglob("*.wandb")), "no offline W&B run was written"


@pytest.mark.parametrize("tool", sorted(TOOLS))
def test_every_tool_has_help(tool):
    result = run_cli(tool, "--help")
    assert result.returncode == 0, result.stderr
    assert f"graspgen {tool}" in result.stdout


def test_single_command_ddp_launches_both_ranks(tmp_path):
    # Lightning re-runs sys.argv for rank 1: the CLI must leave its arguments there.
    result = run_cli(
        "fit", *TOY, *FAST, "--trainer.strategy", "ddp", "--trainer.devices", "2",
        "--trainer.default_root_dir", str(tmp_path), "--checkpoint.dirpath", str(tmp_path / "ckpt"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert (tmp_path / "ckpt" / "last.ckpt").is_file()
