"""``graspgen config``: the bundled LightningCLI configs, as package data."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from graspgen.cli.config import config_root, list_configs, read_config
from graspgen.cli.main import main

REPO = Path(__file__).resolve().parents[2]


def test_lists_every_bundled_config(capsys):
    assert main(["config"]) == 0
    names = capsys.readouterr().out.split()
    assert names == list_configs()
    assert "stage_liftup_synthetic" in names and "logger/wandb" in names
    # 12 reference stage configs + 6 CPU-sized twins; 6 pretraining configs + 3 twins
    assert len([n for n in names if n.startswith("stage_")]) == 18
    assert len([n for n in names if n.startswith("pretrain_")]) == 9
    assert len([n for n in names if n.endswith("_cpu")]) == 9


def test_the_configs_are_the_packaged_ones():
    root = Path(str(config_root()))
    if (REPO / "graspgen" / "configs").is_dir():
        assert root == REPO / "graspgen" / "configs"
    # examples/configs (a link to graspgen/configs) and the package data are the same files
    for name in list_configs():
        assert read_config(name) == (REPO / "examples" / "configs" / f"{name}.yaml").read_text(encoding="utf-8")


@pytest.mark.parametrize("name", ["stage_liftup_synthetic", "stage_liftup_synthetic.yaml"])
def test_prints_one_config(capsys, name):
    assert main(["config", name]) == 0
    out = capsys.readouterr().out
    assert out == read_config("stage_liftup_synthetic")
    assert "model" in yaml.safe_load(out)


def test_out_writes_the_file(tmp_path, capsys):
    out = tmp_path / "sub" / "wandb.yaml"
    assert main(["config", "logger/wandb", "--out", str(out)]) == 0
    assert capsys.readouterr().out == ""
    assert out.read_text(encoding="utf-8") == read_config("logger/wandb")


def test_unknown_name_lists_the_names(capsys):
    assert main(["config", "no_such_config"]) == 2
    err = capsys.readouterr().err
    assert "no_such_config" in err and "stage_liftup_synthetic" in err


def test_out_without_name_is_an_error(tmp_path, capsys):
    assert main(["config", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "needs a NAME" in capsys.readouterr().err


def test_python_dash_m_graspgen_runs_the_cli():
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    result = subprocess.run([sys.executable, "-m", "graspgen", "config"], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr
    assert "stage_liftup_synthetic" in result.stdout.split()
    version = subprocess.run([sys.executable, "-m", "graspgen", "--version"], capture_output=True, text=True, env=env)
    assert version.returncode == 0 and version.stdout.strip().startswith("graspgen ")
