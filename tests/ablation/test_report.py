"""The ablation report's arithmetic (:mod:`graspgen.ablation.report`) on hand-written run files.

The run files are written as :func:`graspgen.ablation.runner.execute_run` writes them
(``<out>/runs/<name>.json`` through ``write_json_atomic``, the same record fields) and read back
with the runner's own loader; the expected means, sample stds and paired differences are worked
out by hand in the comments.
"""

from __future__ import annotations

import json
import math
import statistics
from pathlib import Path

import pytest

import graspgen.synthetic
from graspgen.ablation.records import LOSS_VARIANTS, STAGE_CLASSES, VAL_METRIC, RunSpec, write_json_atomic
from graspgen.ablation.report import _paired, _stats, summarise, write_report
from graspgen.ablation.runner import _fingerprint, _load_finished, plan_runs, run_ablation
from graspgen.ablation.sizes import sizes_for

SIZES = sizes_for("tiny", seeds=3)  # fractions (1.0, 0.1)


def _record(spec: RunSpec, data: Path, out: Path, test: dict | None = None, seconds: float = 2.0) -> dict:
    """A run's JSON record with the fields execute_run writes."""
    rec = {
        "name": spec.name,
        "spec": spec.as_dict(),
        "fingerprint": _fingerprint(spec, SIZES, data),
        "sizes": SIZES.as_dict(),
        "data": str(data),
        "torch_threads": 1,
    }
    if spec.kind == "pretrain":
        ckpt = out / "pretrain" / f"{spec.stage}.ckpt"
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        ckpt.write_bytes(b"")  # the runner only checks that the checkpoint is there
        rec.update(task="task", steps=4, checkpoint=str(ckpt), split_sizes={"train": 8, "val": 2, "test": 2},
                   val={"val/loss": 1.0}, backbone={}, backbone_shapes={})  # fmt: skip
    else:
        ckpt = str(out / "pretrain" / f"{spec.stage}.ckpt") if spec.init == "pretrained" else None
        key = VAL_METRIC[spec.stage]
        rec.update(
            stage_class=STAGE_CLASSES[spec.stage], steps=4, backbone_ckpt=ckpt,
            split_sizes={"train": 8, "val": 2, "test": 2}, hparams={}, param_shapes={},
            curve=[{"step": 0, key: 0.5}, {"step": 4, key: 0.25}], val_metric=key, test=dict(test or {}),
        )  # fmt: skip
    rec["seconds"] = seconds
    rec["finished"] = "2024-01-01T00:00:00+00:00"
    return rec


def _ft(stage: str, init: str, fraction: float, seed: int, loss: str = "full") -> RunSpec:
    return RunSpec("finetune", stage, init, fraction, seed, loss)


# Hand-written results (metres unless the key says otherwise); None: the metric is missing in the run
# (a non-finite value is written as null by the runner).
LIFTUP = {
    # fraction 1.0: scratch 10, 12, 14 cm → 12.00 ± 2.00; pretrained 9, 13, 8 cm → mean 10.00,
    # std √((1² + 3² + 2²) / 2) = √7 = 2.6458 cm; paired by seed: −1, +1, −6 → −2.00 cm, better in 2 of 3
    _ft("liftup", "scratch", 1.0, 0): {"test/ade": 0.10, "test/ade_right_hand": 0.2},
    _ft("liftup", "scratch", 1.0, 1): {"test/ade": 0.12, "test/ade_right_hand": None},
    _ft("liftup", "scratch", 1.0, 2): {"test/ade": 0.14, "test/ade_right_hand": 0.4},
    _ft("liftup", "pretrained", 1.0, 2): {"test/ade": 0.08},  # written out of seed order on purpose
    _ft("liftup", "pretrained", 1.0, 0): {"test/ade": 0.09},
    _ft("liftup", "pretrained", 1.0, 1): {"test/ade": 0.13},
    # fraction 0.1: scratch seed 0 only → 50.00 alone; pretrained 40, 70 cm → 55.00 ± 21.21;
    # paired: only seed 0 has both → −10.00 cm, better in 1 of 1
    _ft("liftup", "scratch", 0.1, 0): {"test/ade": 0.5},
    _ft("liftup", "pretrained", 0.1, 0): {"test/ade": 0.4},
    _ft("liftup", "pretrained", 0.1, 1): {"test/ade": 0.7},
}
INFILLING = {
    # pretrained 100 %, full loss: 5, 6, 7 cm → 6.00 ± 1.00; the loss variants must not count here
    _ft("infilling", "pretrained", 1.0, 0): {"test/ade": 0.05, "test/foot_skating": 0.1, "test/ade_linear": 0.2},
    _ft("infilling", "pretrained", 1.0, 1): {"test/ade": 0.06, "test/foot_skating": 0.3, "test/ade_linear": 0.2},
    _ft("infilling", "pretrained", 1.0, 2): {"test/ade": 0.07, "test/foot_skating": 0.2, "test/ade_linear": 0.2},
    # no_acc: 30, 40, 50 cm → 40.00 ± 10.00; no_foot: one seed, 90 cm
    _ft("infilling", "pretrained", 1.0, 0, "no_acc"): {"test/ade": 0.30},
    _ft("infilling", "pretrained", 1.0, 1, "no_acc"): {"test/ade": 0.40},
    _ft("infilling", "pretrained", 1.0, 2, "no_acc"): {"test/ade": 0.50},
    _ft("infilling", "pretrained", 1.0, 0, "no_foot"): {"test/ade": 0.90},
    # scratch 100 %: 8 cm (seed 1 only) → paired with pretrained seed 1: 6 − 8 = −2.00 cm, better in 1 of 1
    _ft("infilling", "scratch", 1.0, 1): {"test/ade": 0.08, "test/foot_skating": 0.5, "test/ade_linear": 0.2},
}
GRASP_POSE = {
    # scratch 100 %: recon ADE 3, 5 cm → 4.00 ± 1.41; contact 50, 70 % → 60.0 ± 14.1; no pretrained
    # run, so no paired line
    _ft("grasp_pose", "scratch", 1.0, 0): {"test/recon_ade": 0.03, "harness/contact_ratio_pct": 50.0},
    _ft("grasp_pose", "scratch", 1.0, 1): {"test/recon_ade": 0.05, "harness/contact_ratio_pct": 70.0},
}
PRETRAINS = [RunSpec("pretrain", stage) for stage in ("grasp_pose", "infilling", "liftup")]


@pytest.fixture
def written(tmp_path) -> tuple[Path, Path, dict[str, dict]]:
    """``(out, data, runs)``: the hand-written records as files under ``out/runs``, read back
    with the runner's loader (in plan order, as the runner collects them)."""
    out, data = tmp_path / "ablation", tmp_path / "data"
    data.mkdir()
    for spec in PRETRAINS:
        write_json_atomic(out / "runs" / f"{spec.name}.json", _record(spec, data, out))
    for spec, test in {**LIFTUP, **INFILLING, **GRASP_POSE}.items():
        write_json_atomic(out / "runs" / f"{spec.name}.json", _record(spec, data, out, test))
    runs = {}
    for spec in plan_runs(SIZES):
        rec = _load_finished(out / "runs" / f"{spec.name}.json", _fingerprint(spec, SIZES, data))
        if rec is not None:
            runs[spec.name] = rec
    assert len(runs) == len(PRETRAINS) + len(LIFTUP) + len(INFILLING) + len(GRASP_POSE)
    return out, data, runs


def _close(cell: dict | None, mean: float, std: float, n: int) -> None:
    assert cell is not None
    assert cell["n"] == n
    assert cell["mean"] == pytest.approx(mean, abs=1e-12)
    assert cell["std"] == pytest.approx(std, abs=1e-12)


def _flat(tree, prefix: str = "") -> dict:
    """A nested summary as ``{"a/b/c": number}`` (seed lists as numbers ``seeds/i``; None as nan)."""
    if isinstance(tree, dict):
        return {k: v for key, sub in tree.items() for k, v in _flat(sub, f"{prefix}{key}/").items()}
    if isinstance(tree, list):
        return {f"{prefix}{i}": float(v) for i, v in enumerate(tree)} | {f"{prefix}len": float(len(tree))}
    return {prefix: math.nan if tree is None else float(tree)}


def test_stats_are_the_mean_and_sample_std_of_the_finite_values():
    mean, std, n = _stats([1.0, 2.0, 3.0, 4.0])
    assert (mean, n) == (2.5, 4) and std == pytest.approx(math.sqrt(5 / 3))  # (2.25 + 0.25) · 2 / 3
    assert _stats([1.0, None, float("nan"), float("inf"), 3.0]) == (2.0, pytest.approx(math.sqrt(2)), 2)
    assert _stats([7.0]) == (7.0, 0.0, 1)  # one seed: no spread
    assert _stats([]) is None and _stats([None, float("nan")]) is None


def test_summary_per_stage_and_setting(written):
    _, _, runs = written
    summary = summarise(runs, SIZES)
    assert set(summary) == {"grasp_pose", "infilling", "liftup", "infilling_loss_ablation"}
    for stage in ("grasp_pose", "infilling", "liftup"):
        assert set(summary[stage]) == {"scratch@1", "pretrained@1", "scratch@0.1", "pretrained@0.1"}
    lift = summary["liftup"]
    _close(lift["scratch@1"]["test/ade"], 0.12, 0.02, 3)
    _close(lift["pretrained@1"]["test/ade"], 0.10, math.sqrt(7) / 100, 3)
    _close(lift["scratch@1"]["test/ade_right_hand"], 0.3, math.sqrt(0.02), 2)  # the missing seed left out
    assert lift["pretrained@1"]["test/ade_right_hand"] is None  # in no run
    assert lift["pretrained@1"]["seeds"] == [0, 1, 2]  # sorted, whatever the order of the files
    _close(lift["scratch@0.1"]["test/ade"], 0.5, 0.0, 1)
    _close(lift["pretrained@0.1"]["test/ade"], 0.55, math.sqrt(0.045), 2)
    assert lift["pretrained@0.1"]["seeds"] == [0, 1]

    infill = summary["infilling"]
    _close(infill["pretrained@1"]["test/ade"], 0.06, 0.01, 3)  # the loss variants are not in this row
    assert infill["pretrained@1"]["seeds"] == [0, 1, 2]
    _close(infill["pretrained@1"]["test/foot_skating"], 0.2, 0.1, 3)
    _close(infill["scratch@1"]["test/ade"], 0.08, 0.0, 1)
    assert infill["scratch@0.1"]["test/ade"] is None and infill["scratch@0.1"]["seeds"] == []

    losses = summary["infilling_loss_ablation"]
    assert set(losses) == set(LOSS_VARIANTS)
    assert losses["full"] == {k: v for k, v in infill["pretrained@1"].items()}  # the same runs
    _close(losses["no_acc"]["test/ade"], 0.40, 0.10, 3)
    _close(losses["no_foot"]["test/ade"], 0.90, 0.0, 1)
    assert losses["no_acc_foot"]["test/ade"] is None and losses["no_acc_foot"]["seeds"] == []

    # whatever the order of the runs (up to the round-off of summing in another order)
    assert _flat(summarise(dict(reversed(list(runs.items()))), SIZES)) == pytest.approx(
        _flat(summary), abs=1e-12, nan_ok=True
    )
    pose = summary["grasp_pose"]["scratch@1"]
    _close(pose["test/recon_ade"], 0.04, math.sqrt(2) / 100, 2)
    _close(pose["harness/contact_ratio_pct"], 60.0, math.sqrt(200), 2)
    assert pose["harness/apd"] is None and summary["grasp_pose"]["pretrained@1"]["seeds"] == []


def test_pretrained_minus_scratch_is_paired_by_seed(written):
    _, _, runs = written
    assert _paired(runs, "liftup", 1.0, "test/ade") == (
        "100% data: pretrained − scratch = -2.00 cm (better in 2 of 3 seeds)"  # (−1 + 1 − 6) / 3
    )
    assert _paired(runs, "liftup", 0.1, "test/ade") == (
        "10% data: pretrained − scratch = -10.00 cm (better in 1 of 1 seeds)"  # seed 1 has no scratch run
    )
    assert _paired(runs, "infilling", 1.0, "test/ade") == (
        "100% data: pretrained − scratch = -2.00 cm (better in 1 of 1 seeds)"  # seed 1 only; no loss variant
    )
    # a metric missing on one side of a pair leaves that pair out: right-hand ADE has no pretrained value
    assert _paired(runs, "liftup", 1.0, "test/ade_right_hand") == ""
    assert _paired(runs, "grasp_pose", 1.0, "test/recon_ade") == ""  # no pretrained run at all
    # worse everywhere: the count of better seeds is 0
    worse = json.loads(json.dumps(runs))
    for seed in (0, 1, 2):
        worse[f"liftup-pretrained-f100-s{seed}"]["test"]["test/ade"] = 0.2 + seed / 100
    assert _paired(worse, "liftup", 1.0, "test/ade") == (
        "100% data: pretrained − scratch = +9.00 cm (better in 0 of 3 seeds)"  # (10 + 9 + 8) / 3
    )
    # a tie is not better
    worse["liftup-pretrained-f100-s1"]["test"]["test/ade"] = 0.12
    assert _paired(worse, "liftup", 1.0, "test/ade") == (
        "100% data: pretrained − scratch = +6.00 cm (better in 0 of 3 seeds)"  # (10 + 0 + 8) / 3
    )


def test_the_markdown_tables_show_those_numbers(written):
    out, _, runs = written
    plan = plan_runs(SIZES)
    meta = {"command": "graspgen ablate --size tiny", "date": "2024-01-01", "machine": "test", "wall_s": 60.0,
            "data_build_s": 1.0, "runs_run": 0, "runs_skipped": len(runs), "failures": {}, "data": "data"}  # fmt: skip
    report = write_report(out, SIZES, plan, runs, meta)
    md = (out / "results.md").read_text()
    lines = md.splitlines()

    def row(section: str, label: str) -> str:
        start = next(i for i, line in enumerate(lines) if line.startswith("## ") and section in line)
        return next(line for line in lines[start:] if line.startswith(f"| {label} |"))

    assert row("LiftUp", "from scratch, 100% data") == "| from scratch, 100% data | 12.00 ± 2.00 | 30.00 ± 14.14 | 3 |"
    assert row("LiftUp", "pretrained, 100% data") == "| pretrained, 100% data | 10.00 ± 2.65 | — | 3 |"
    assert row("LiftUp", "from scratch, 10% data") == "| from scratch, 10% data | 50.00 | — | 1 |"
    assert row("LiftUp", "pretrained, 10% data") == "| pretrained, 10% data | 55.00 ± 21.21 | — | 2 |"
    assert (
        "marker ADE: 100% data: pretrained − scratch = -2.00 cm (better in 2 of 3 seeds); "
        "10% data: pretrained − scratch = -10.00 cm (better in 1 of 1 seeds)."
    ) in lines
    assert row("GraspPoseVAE", "from scratch, 100% data") == (
        "| from scratch, 100% data | 4.00 ± 1.41 | — | 60.0 ± 14.1 | — | 2 |"
    )
    assert not any(line.startswith("recon. marker ADE:") for line in lines)  # nothing to pair
    assert (
        row("TemporalInfilling", "pretrained, 100% data")
        == "| pretrained, 100% data | 6.00 ± 1.00 | — | — | 20.0 ± 10.0 | 3 |"
    )
    assert row("TemporalInfilling", "linear interpolation (reference)") == (
        "| linear interpolation (reference) | 20.00 | — | — | — | — |"
    )
    assert row("Infilling loss ablation", "full loss") == "| full loss | 6.00 ± 1.00 | — | — | 20.0 ± 10.0 | 3 |"
    assert row("Infilling loss ablation", "− L_acc (γ = 0)") == "| − L_acc (γ = 0) | 40.00 ± 10.00 | — | — | — | 3 |"
    assert row("Infilling loss ablation", "− L_foot (ζ = 0)") == "| − L_foot (ζ = 0) | 90.00 | — | — | — | 1 |"
    assert row("Infilling loss ablation", "− L_acc − L_foot") == "| − L_acc − L_foot | — | — | — | — | 0 |"
    # which runs are there: every one written, the others listed as missing (in plan order)
    missing = [p.name for p in plan if p.name not in runs]
    assert report["missing"] == missing and len(missing) == len(plan) - len(runs)
    assert f"- runs finished: {len(runs)} of {len(plan)}; **missing**: {', '.join(missing)}" in lines
    assert [r["name"] for r in report["runs"]] == [p.name for p in plan if p.name in runs]
    # compute over all runs: 18 records of 2 s = 0.6 min
    assert f"compute over all runs {len(runs) * 2.0 / 60:.1f} min" in md
    assert json.loads((out / "results.json").read_text())["summary"] == summarise(runs, SIZES)


def test_the_runner_rebuilds_the_report_from_its_run_files(tmp_path, monkeypatch):
    """``run_ablation`` over a folder where every run of the plan has its file: nothing is run,
    and the report is the summary of exactly those files."""
    out, data = tmp_path / "ablation", tmp_path / "data"
    data.mkdir()
    monkeypatch.setattr(graspgen.synthetic, "build_synthetic", lambda *a, **k: None)  # the data is not read
    monkeypatch.setattr(
        "graspgen.ablation.runner.execute_run", lambda *a, **k: pytest.fail("a finished run was run again")
    )
    given = {**LIFTUP, **INFILLING, **GRASP_POSE}
    for spec in plan_runs(SIZES):
        if spec.kind == "pretrain":
            rec = _record(spec, data, out)
        else:
            # the hand-written values where there are some; a far-off value elsewhere, so that
            # a row taking in the wrong runs would show it
            rec = _record(spec, data, out, given.get(spec, {"test/ade": 10.0, "test/recon_ade": 10.0}))
        write_json_atomic(out / "runs" / f"{spec.name}.json", rec)
    report = run_ablation(out, SIZES, data=data, progress=False)
    assert report["meta"]["runs_run"] == 0 and report["meta"]["runs_skipped"] == len(plan_runs(SIZES))
    assert report["missing"] == []
    lift = report["summary"]["liftup"]
    _close(lift["scratch@1"]["test/ade"], 0.12, 0.02, 3)
    _close(lift["pretrained@1"]["test/ade"], 0.10, math.sqrt(7) / 100, 3)
    _close(report["summary"]["infilling_loss_ablation"]["no_acc"]["test/ade"], 0.40, 0.10, 3)
    # with the filler runs, liftup scratch 10 % is 0.5, 10, 10 (seeds 0, 1, 2)
    _close(lift["scratch@0.1"]["test/ade"], statistics.mean([0.5, 10, 10]), statistics.stdev([0.5, 10, 10]), 3)
    assert (out / "results.md").is_file() and (out / "val_curves.png").read_bytes()[:4] == b"\x89PNG"
    assert summarise({r["name"]: r for r in report["runs"]}, SIZES) == report["summary"]
