"""Every bundled config says what it costs, parses with the LightningCLI, and every reference
synthetic config has a CPU-sized ``*_cpu`` twin of the same task (benchmarks/bench_configs.py)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from graspgen.cli.main import main

CONFIGS = Path(__file__).resolve().parents[2] / "graspgen" / "configs"
ALL = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
TWINS = [n for n in ALL if n.endswith("_cpu")]
SYNTHETIC = [n for n in ALL if "_synthetic" in n and not n.endswith("_cpu")]
COST = re.compile(r"^# Cost: ~[\d.]+ s/step on a 2-core CPU \(batch \d+\).*reference size for a GPU")
TWIN = re.compile(r"^# CPU-sized twin of (\S+)\.yaml: ≈ \d+(\.\d+)? (s|min)\b.* on a 2-core CPU")


def _header(name: str) -> list[str]:
    lines = (CONFIGS / f"{name}.yaml").read_text(encoding="utf-8").splitlines()
    return lines[: next(i for i, line in enumerate(lines) if not line.startswith("#"))]


def _load(name: str) -> dict:
    return yaml.safe_load((CONFIGS / f"{name}.yaml").read_text(encoding="utf-8"))


def test_the_config_set():
    assert len(ALL) == 27 and len(TWINS) == 9 and len(SYNTHETIC) == 9
    assert sorted(TWINS) == sorted(f"{n}_cpu" for n in SYNTHETIC)


@pytest.mark.parametrize("name", ALL)
def test_every_config_states_its_cost(name):
    header = _header(name)
    if name.endswith("_cpu"):
        match = [TWIN.match(line) for line in header if TWIN.match(line)]
        assert match, f"{name}: no '# CPU-sized twin of <name>.yaml: ≈ T on a 2-core CPU' line in {header}"
        assert match[0].group(1) == name.removesuffix("_cpu")
    else:
        assert any(COST.match(line) for line in header), (
            f"{name}: no '# Cost: ~X s/step on a 2-core CPU (batch B) …' line"
        )


@pytest.mark.parametrize("name", ALL)
def test_every_config_parses_with_the_cli(name, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["fit", "--config", str(CONFIGS / f"{name}.yaml"), "--print_config"])
    assert exit_info.value.code in (0, None)
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["model"]["class_path"] == _load(name)["model"]["class_path"]
    assert printed["checkpoint"]["dirpath"] == f"runs/{name}/checkpoints"
    assert printed["trainer"]["default_root_dir"] == f"runs/{name}"


@pytest.mark.parametrize("name", TWINS)
def test_twin_is_the_same_task_cpu_sized(name):
    twin, reference = _load(name), _load(name.removesuffix("_cpu"))
    assert twin["model"]["class_path"] == reference["model"]["class_path"]
    assert twin["data"]["class_path"] == reference["data"]["class_path"]
    assert twin["data"]["init_args"]["cache_dir"] == reference["data"]["init_args"]["cache_dir"]
    assert twin["data"]["init_args"]["batch_size"] == 16
    assert 0 < twin["trainer"]["max_steps"] <= 5000 and "max_epochs" not in twin["trainer"]
    args = twin["model"]["init_args"]
    ref_args = reference["model"]["init_args"]
    assert ("backbone_ckpt" in args) == ("backbone_ckpt" in ref_args)
    if "backbone" in args:  # a pretraining task or a stage from scratch
        assert args["backbone"]["class_path"] == ref_args["backbone"]["class_path"]
        assert args["backbone"]["init_args"]["dim"] <= ref_args["backbone"]["init_args"]["dim"]
        assert args["backbone"].get("init_args", {}).get("residual", True) is True
    if "dim" in args:
        assert args["dim"] <= ref_args["dim"]
    if "grasp_pose" in name:
        assert args["attention_points"] == 128


@pytest.mark.parametrize(
    "stage,task", [("grasp_pose", "masked_marker"), ("infilling", "motion_denoising"), ("liftup", "liftup")]
)
def test_pretrained_twin_loads_its_pretraining_twin(stage, task):
    """A *_pretrained_cpu twin starts from the pretrain_*_synthetic_cpu run (its backbone rebuilt
    from that checkpoint), and its scratch twin builds the same backbone."""
    args = _load(f"stage_{stage}_synthetic_pretrained_cpu")["model"]["init_args"]
    pre = _load(f"pretrain_{task}_synthetic_cpu")
    backbone = pre["model"]["init_args"]["backbone"]
    assert args["backbone_ckpt"] == f"{pre['checkpoint']['dirpath']}/last.ckpt"
    scratch = dict(_load(f"stage_{stage}_synthetic_cpu")["model"]["init_args"])
    assert scratch.pop("backbone") == backbone
    # the same model as the from-scratch twin (only the learning rate and the checkpoint may differ)
    mine = {k: v for k, v in args.items() if k not in ("backbone_ckpt", "freeze_backbone")}
    assert {k: v for k, v in mine.items() if k != "lr"} == {k: v for k, v in scratch.items() if k != "lr"}
