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
    return subprocess.run(
        [sys.executable, "-m", "graspgen.cli.main", *args], capture_output=True, text=True, env=full_env
    )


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


def _metrics(csv_path: Path) -> list[dict[str, str]]:
    import csv

    with open(csv_path) as f:
        return list(csv.DictReader(f))


def test_fit_twice_in_same_folder_then_test_from_checkpoint(tmp_path):
    import torch

    from tests.cli.toy import ToyData, ToyRegression

    root = tmp_path / "runs" / "toy"  # the working directory is tmp_path (tests/conftest.py)
    args = ["fit", *TOY, *FAST, "--trainer.default_root_dir", str(root)]
    assert main(args) == 0
    assert main(args) == 0  # a second run must not fail on the existing config.yaml
    # The default CSV logger writes under --trainer.default_root_dir, not under the working directory.
    logs = root / "lightning_logs" / "graspgen"
    assert not (tmp_path / "lightning_logs").exists()
    assert sorted(p.name for p in logs.iterdir()) == ["version_0", "version_1"]
    fit_rows = _metrics(logs / "version_0" / "metrics.csv")  # default logger: CSV, no network
    assert any(r.get("val/loss") for r in fit_rows)
    ckpts = sorted(root.rglob("last.ckpt"))
    best = sorted(root.rglob("best-*.ckpt"))
    assert ckpts and best
    assert best[0].name.startswith("best-epoch=0-step=")  # the name docs/pretraining.md shows
    assert main(["test", *TOY, *FAST, "--ckpt_path", str(ckpts[-1]), "--trainer.default_root_dir", str(root)]) == 0
    # The test run logged test/loss of the checkpoint's weights: recompute it directly.
    rows = [r for r in _metrics(logs / "version_2" / "metrics.csv") if r.get("test/loss")]
    assert len(rows) == 1, rows
    model = ToyRegression.load_from_checkpoint(ckpts[-1], weights_only=True)
    x, y = ToyData().data.tensors
    with torch.no_grad():
        batch_losses = [torch.nn.functional.mse_loss(model.net(x[i : i + 8]), y[i : i + 8]) for i in range(0, 32, 8)]
    expected = float(torch.stack(batch_losses).mean())  # Lightning's epoch mean over equal batches
    assert float(rows[0]["test/loss"]) == pytest.approx(expected, rel=1e-5)
    assert expected > 0  # one epoch does not fit the toy data exactly: the check is not vacuous


def test_custom_logger_save_dir_is_kept(tmp_path):
    out = tmp_path / "mine"
    args = ["fit", *TOY, *FAST, "--trainer.default_root_dir", str(tmp_path / "run"),
            "--trainer.logger.init_args.save_dir", str(out)]  # fmt: skip
    assert main(args) == 0
    assert (out / "graspgen" / "version_0" / "metrics.csv").is_file()
    assert not (tmp_path / "run" / "lightning_logs").exists()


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
