"""``graspgen ablate``: the pretraining ablation end to end on the tiny synthetic build."""

from __future__ import annotations

import json
import math
import os

import pytest

from graspgen.ablation import SIZES, plan_runs, sizes_for
from graspgen.cli.main import main


def _ablate(out, data, *extra: str) -> int:
    return main(
        ["ablate", "--size", "tiny", "--seeds", "1", "--out", str(out), "--data", data, "--threads", "1", *extra]
    )


def _finite_numbers(d: dict) -> list[str]:
    """Keys whose values are not finite numbers (None counts as not finite)."""
    return [k for k, v in d.items() if not (isinstance(v, int | float) and math.isfinite(v))]


def test_the_plan_has_every_run_once():
    medium = plan_runs(SIZES["medium"])
    names = [r.name for r in medium]
    assert len(names) == len(set(names)) == 3 + 3 * 2 * 2 * 3 + 3 * 3  # 48
    assert all(r.needs in names[:3] for r in medium if r.init == "pretrained")
    assert [r.kind for r in medium[:3]] == ["pretrain"] * 3
    assert len(plan_runs(sizes_for("tiny", seeds=1))) == 18
    with pytest.raises(ValueError, match="unknown ablation size"):
        sizes_for("huge")


@pytest.fixture(scope="module")
def tiny_ablation(synthetic_cache_dir, tmp_path_factory):
    """The tiny ablation, one seed, in one process (``--jobs 1``): its output folder."""
    out = tmp_path_factory.mktemp("tiny_ablation") / "ablation"
    assert _ablate(out, synthetic_cache_dir, "--jobs", "1") == 0
    return out


def test_ablate_tiny_end_to_end_and_rerun_skips(tiny_ablation, synthetic_cache_dir, capsys):
    out = tiny_ablation
    for name in ("results.md", "results.json", "val_curves.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert (out / "val_curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for stage in ("grasp_pose", "infilling", "liftup"):
        assert (out / "pretrain" / f"{stage}.ckpt").is_file()

    results = json.loads((out / "results.json").read_text())
    plan = [p["name"] for p in results["plan"]]
    runs = {r["name"]: r for r in results["runs"]}
    assert results["missing"] == [] and set(runs) == set(plan) and len(plan) == 18
    assert not results["meta"]["failures"]
    for name, run in runs.items():
        assert (out / "runs" / f"{name}.json").is_file()
        if run["spec"]["kind"] == "finetune":
            test = {k: v for k, v in run["test"].items() if not k.startswith("harness/gt_")}
            assert test and not _finite_numbers(test), (name, _finite_numbers(test))
            assert run["curve"] and run["curve"][0]["step"] == 0 and run["curve"][-1]["step"] == run["steps"]
            assert all(math.isfinite(p[run["val_metric"]]) for p in run["curve"])
        else:
            assert math.isfinite(run["val"]["val/loss"])

    # Scratch and pretrained differ only in the initialisation: the same constructor arguments,
    # parameter names and shapes, steps and data; the pretrained backbone is the stage's backbone.
    for stage in ("grasp_pose", "infilling", "liftup"):
        for fraction in ("f100", "f010"):
            scratch, pretrained = runs[f"{stage}-scratch-{fraction}-s0"], runs[f"{stage}-pretrained-{fraction}-s0"]
            assert scratch["param_shapes"] == pretrained["param_shapes"]
            assert scratch["hparams"] == pretrained["hparams"]
            assert scratch["steps"] == pretrained["steps"] and scratch["split_sizes"] == pretrained["split_sizes"]
            assert scratch["backbone_ckpt"] is None and pretrained["backbone_ckpt"].endswith(f"{stage}.ckpt")
        backbone = {
            k[len("backbone.") :]: v
            for k, v in runs[f"{stage}-scratch-f100-s0"]["param_shapes"].items()
            if k.startswith("backbone.")
        }
        assert backbone == runs[f"pretrain-{stage}"]["backbone_shapes"]
        # 10 % of the training split, at least one item
        assert (
            runs[f"{stage}-scratch-f010-s0"]["split_sizes"]["train"]
            < runs[f"{stage}-scratch-f100-s0"]["split_sizes"]["train"]
        )
    assert runs["infilling-pretrained-f100-s0-no_acc_foot"]["hparams"]["loss"]["init_args"]["gamma"] == 0.0
    assert runs["infilling-pretrained-f100-s0-no_acc_foot"]["hparams"]["loss"]["init_args"]["zeta"] == 0.0

    md = (out / "results.md").read_text()
    for heading in (
        "GraspPoseVAE",
        "TemporalInfilling",
        "LiftUp",
        "Infilling loss ablation",
        "linear interpolation",
        "− L_foot",
    ):
        assert heading in md
    assert "runs finished: 18 of 18" in md and "graspgen ablate" in md

    # A rerun skips every finished run and rebuilds the report from them.
    capsys.readouterr()
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    os.remove(out / "results.md")
    assert _ablate(out, synthetic_cache_dir) == 0
    printed = capsys.readouterr().out
    assert "18 already finished (skipped), 0 to run" in printed
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")} == stamps
    assert (out / "results.md").is_file()
    again = json.loads((out / "results.json").read_text())
    assert again["meta"]["runs_skipped"] == 18 and again["meta"]["runs_run"] == 0
    assert again["summary"] == results["summary"]


def test_ablate_tiny_in_two_processes(tiny_ablation, synthetic_cache_dir, tmp_path):
    """``--jobs 2`` (what ``make ablation`` runs, the medium preset's default): two spawned
    worker processes finish every run of the plan, write the report, and get the numbers the
    runs get in one process (each run is seeded and runs on one thread either way)."""
    out = tmp_path / "ablation"
    assert _ablate(out, synthetic_cache_dir, "--jobs", "2", "--fractions", "1", "--no-progress") == 0
    results = json.loads((out / "results.json").read_text())
    assert results["missing"] == [] and len(results["runs"]) == 3 + 6 + 3
    assert not results["meta"]["failures"] and "2 job(s)" in results["meta"]["machine"]
    assert (out / "results.md").is_file() and "runs finished: 12 of 12" in (out / "results.md").read_text()
    for run in results["runs"]:
        one = json.loads((tiny_ablation / "runs" / f"{run['name']}.json").read_text())
        assert run["fingerprint"] == one["fingerprint"], run["name"]
        if run["spec"]["kind"] == "pretrain":
            assert run["val"] == one["val"], run["name"]
        else:
            assert run["test"] == one["test"], run["name"]
            assert run["curve"] == one["curve"], run["name"]
