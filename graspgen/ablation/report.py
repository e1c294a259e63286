"""The ablation report: ``results.md`` (a table per stage, mean ± std over seeds, and the
infilling loss ablation), ``results.json`` (every run) and ``val_curves.png`` (validation metric
vs step, scratch vs pretrained, per stage and data fraction)."""

from __future__ import annotations

import math
import os
import tempfile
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
from graspgen.ablation.sizes import AblationSizes
from graspgen.data.cache import atomic_write_text

__all__ = ["COLUMNS", "summarise", "write_report", "plot_curves"]

# (metric key in a run's "test", column label with unit, scale to the unit, decimals)
COLUMNS: dict[str, list[tuple[str, str, float, int]]] = {
    "grasp_pose": [
        ("test/recon_ade", "recon. marker ADE (cm) ↓", 100.0, 2),
        ("harness/apd", "APD (cm) ↑", 100.0, 2),
        ("harness/contact_ratio_pct", "hand contact (%) ↑", 1.0, 1),
        ("harness/penetration_cm", "penetration (cm) ↓", 1.0, 2),
    ],
    "infilling": [
        ("test/ade", "joint ADE (cm) ↓", 100.0, 2),
        ("test/pskl_pred_to_gt", "PSKL-J pred→GT ↓", 1.0, 3),
        ("test/pskl_gt_to_pred", "PSKL-J GT→pred ↓", 1.0, 3),
        ("test/foot_skating", "foot skating (%) ↓", 100.0, 1),
    ],
    "liftup": [
        ("test/ade", "marker ADE (cm) ↓", 100.0, 2),
        ("test/ade_right_hand", "right-hand marker ADE (cm) ↓", 100.0, 2),
    ],
}
LOSS_LABELS = {
    "full": "full loss",
    "no_acc": "− L_acc (γ = 0)",
    "no_foot": "− L_foot (ζ = 0)",
    "no_acc_foot": "− L_acc − L_foot",
}
_INIT_LABELS = {"scratch": "from scratch", "pretrained": "pretrained"}


def _stats(values: list[float]) -> tuple[float, float, int] | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    if not values:
        return None
    n = len(values)
    mean = sum(values) / n
    std = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else 0.0
    return mean, std, n


def _cell(values: list[float], scale: float, decimals: int) -> str:
    st = _stats([v * scale if v is not None else None for v in values])
    if st is None:
        return "—"
    mean, std, n = st
    return f"{mean:.{decimals}f} ± {std:.{decimals}f}" if n > 1 else f"{mean:.{decimals}f}"


def _select(runs: dict[str, dict], **fields) -> list[dict]:
    return [r for r in runs.values() if all(r["spec"].get(k) == v for k, v in fields.items())]


def summarise(runs: dict[str, dict], sizes: AblationSizes) -> dict:
    """Mean, std and n over seeds of every column, per stage and setting (the numbers of the tables)."""
    out: dict = {}
    for stage in STAGES:
        rows = {}
        for fraction in sizes.fractions:
            for init in ("scratch", "pretrained"):
                sel = _select(runs, kind="finetune", stage=stage, init=init, fraction=float(fraction), loss="full")
                rows[f"{init}@{fraction:g}"] = {
                    key: dict(zip(("mean", "std", "n"), st))
                    if (st := _stats([r["test"].get(key) for r in sel]))
                    else None
                    for key, *_ in COLUMNS[stage]
                } | {"seeds": sorted(r["spec"]["seed"] for r in sel)}
        out[stage] = rows
    loss_rows = {}
    for loss in LOSS_VARIANTS:
        sel = _select(runs, kind="finetune", stage="infilling", init="pretrained", fraction=1.0, loss=loss)
        loss_rows[loss] = {
            key: dict(zip(("mean", "std", "n"), st)) if (st := _stats([r["test"].get(key) for r in sel])) else None
            for key, *_ in COLUMNS["infilling"]
        } | {"seeds": sorted(r["spec"]["seed"] for r in sel)}
    out["infilling_loss_ablation"] = loss_rows
    return out


def _paired(runs: dict[str, dict], stage: str, fraction: float, key: str) -> str:
    """ "pretrained − scratch" of the headline metric, paired by seed."""
    pairs = []
    for r in _select(runs, kind="finetune", stage=stage, init="pretrained", fraction=fraction, loss="full"):
        other = _select(
            runs, kind="finetune", stage=stage, init="scratch", fraction=fraction, loss="full", seed=r["spec"]["seed"]
        )
        if other and r["test"].get(key) is not None and other[0]["test"].get(key) is not None:
            pairs.append((r["test"][key] - other[0]["test"][key]) * 100)
    if not pairs:
        return ""
    better = sum(d < 0 for d in pairs)
    mean = sum(pairs) / len(pairs)
    return f"{fraction:.0%} data: pretrained − scratch = {mean:+.2f} cm (better in {better} of {len(pairs)} seeds)"


def _markdown(sizes: AblationSizes, plan: list[RunSpec], runs: dict[str, dict], meta: dict) -> str:
    lines = ["# Generalized pretraining ablation (synthetic data)", ""]
    pre = {stage: runs.get(f"pretrain-{stage}") for stage in STAGES}
    any_ft = {stage: next(iter(_select(runs, kind="finetune", stage=stage, fraction=1.0)), None) for stage in STAGES}
    small_ft = {
        stage: next(iter(_select(runs, kind="finetune", stage=stage, fraction=min(sizes.fractions))), None)
        for stage in STAGES
    }
    lines += [
        f"- command: `{meta['command']}`",
        f"- date: {meta['date']}; machine: {meta['machine']}",
        f"- wall time: {meta['wall_s'] / 60:.1f} min this invocation (synthetic data {meta['data_build_s']:.0f} s; "
        f"{meta['runs_run']} runs run, {meta['runs_skipped']} reused); compute over all runs "
        f"{sum(r.get('seconds', 0) for r in runs.values()) / 60:.1f} min",
        f"- data `{meta['data']}`: {meta.get('data_summary', {}).get('text', '?')}",
        f"- size preset `{sizes.name}` (synthetic build `{sizes.data_size}` when the data is built here); "
        f"seeds {sizes.seeds} (0..{sizes.seeds - 1}); "
        f"fractions {', '.join(f'{f:.0%}' for f in sizes.fractions)} of the training split; "
        f"batch {sizes.batch_size} (pretraining {sizes.pretrain_batch_size})",
        f"- runs finished: {sum(1 for p in plan if p.name in runs)} of {len(plan)}"
        + (
            f"; **missing**: {', '.join(p.name for p in plan if p.name not in runs)}"
            if any(p.name not in runs for p in plan)
            else ""
        ),
        "",
        "| stage | pretraining task (motion cache) | pretrain steps | pretrain train / val items | fine-tune data "
        "| fine-tune steps | train items (100 % / "
        f"{min(sizes.fractions):.0%}) | val / test items |",
        "|---|---|---|---|---|---|---|---|",
    ]
    cache = {"grasp_pose": "grasp_pose", "infilling": "grasp_motion clips", "liftup": "grasp_motion frames"}
    for stage in STAGES:
        p, f, g = pre[stage], any_ft[stage], small_ft[stage]
        ps = p["split_sizes"] if p else {}
        fs = f["split_sizes"] if f else {}
        gs = g["split_sizes"] if g else {}
        lines.append(
            f"| {STAGE_CLASSES[stage]} | {PRETRAINING_CLASSES[stage]} | {sizes.pretrain_steps(stage)} "
            f"| {ps.get('train', '—')} / {ps.get('val', '—')} "
            f"| {cache[stage]} | {sizes.steps(stage)} | {fs.get('train', '—')} / {gs.get('train', '—')} "
            f"| {fs.get('val', '—')} / {fs.get('test', '—')} |"
        )
    timing = []
    for stage in STAGES:
        pre_s = pre[stage]["seconds"] if pre[stage] else None
        ft = [r["seconds"] for r in _select(runs, kind="finetune", stage=stage)]
        timing.append(f"{STAGE_CLASSES[stage]} pretraining {pre_s if pre_s is not None else '—'} s, fine-tune "
                      + (f"{sum(ft) / len(ft):.1f} s mean over {len(ft)}" if ft else "—"))  # fmt: skip
    lines += ["", "Wall time per run (as each run measured it, with its share of the CPUs): " + "; ".join(timing) + "."]
    lines += [
        "",
        "Mean ± std over seeds (sample std; a single seed shows the value alone). ↓ lower is better, ↑ higher.",
        "",
    ]
    titles = {
        "grasp_pose": "GraspPoseVAE (refiner pretrained by masked-marker modelling)",
        "infilling": "TemporalInfilling (backbone pretrained by motion denoising)",
        "liftup": "LiftUp (pretrained joints → markers)",
    }
    notes = {
        "grasp_pose": "recon. ADE: posterior-mean reconstruction of the test grasps (143 markers); "
        "APD, hand contact and "
        f"penetration (right-hand markers vs the object mesh): {sizes.pose_eval_samples} prior samples per test grasp "
        f"({'all' if sizes.pose_eval_conditions is None else f'the first {sizes.pose_eval_conditions}'} test grasps), "
        "as in `graspgen evaluate`'s grasp-pose table.",
        "infilling": "Between the ground-truth start and grasp poses of the test clips; PSKL-J on joint accelerations, "
        "foot skating = share of (step, foot joint) with the foot at most 5 cm high moving faster than "
        "7.5 cm/s horizontally (docs/metrics.md).",
        "liftup": "Markers from ground-truth joints, every frame of the test clips.",
    }
    for stage in STAGES:
        cols = COLUMNS[stage]
        lines += [f"## {titles[stage]}", "", "| setting | " + " | ".join(c[1] for c in cols) + " | seeds |",
                  "|---|" + "---|" * (len(cols) + 1)]  # fmt: skip
        if stage == "infilling":
            linear = _select(runs, kind="finetune", stage="infilling")
            # deterministic (the same test clips in every run): one value, the first run's
            lines.append(
                "| linear interpolation (reference) | "
                + " | ".join(_cell([r["test"].get(k + "_linear") for r in linear[:1]], sc, d) for k, _, sc, d in cols)
                + " | — |"
            )
        for fraction in sizes.fractions:
            for init in ("scratch", "pretrained"):
                sel = _select(runs, kind="finetune", stage=stage, init=init, fraction=float(fraction), loss="full")
                cells = " | ".join(_cell([r["test"].get(k) for r in sel], sc, d) for k, _, sc, d in cols)
                lines.append(f"| {_INIT_LABELS[init]}, {fraction:.0%} data | {cells} | {len(sel)} |")
        lines += [""]
        head = cols[0][0]
        paired = [t for f in sizes.fractions if (t := _paired(runs, stage, float(f), head))]
        if paired:
            lines += [f"{cols[0][1].split(' (')[0]}: " + "; ".join(paired) + ".", ""]
        lines += [notes[stage], ""]
    cols = COLUMNS["infilling"]
    lines += [
        "## Infilling loss ablation (pretrained, 100 % data)",
        "",
        "| loss | " + " | ".join(c[1] for c in cols) + " | seeds |",
        "|---|" + "---|" * (len(cols) + 1),
    ]
    for loss, label in LOSS_LABELS.items():
        sel = _select(runs, kind="finetune", stage="infilling", init="pretrained", fraction=1.0, loss=loss)
        cells = " | ".join(_cell([r["test"].get(k) for r in sel], sc, d) for k, _, sc, d in cols)
        lines.append(f"| {label} | {cells} | {len(sel)} |")
    lines += [
        "",
        "The full-loss row is the pretrained 100 % run of the table above (α, β, γ, δ, ζ = 0.6, 0.1, 0.05, 0.1, 0.15).",
        "",
    ]
    lines += [
        "## Validation curves",
        "",
        "![validation curves](val_curves.png)",
        "",
        "Validation metric of each stage on the val split (VAE: posterior-mean reconstruction ADE; "
        "infilling: joint ADE; LiftUp: marker ADE) against the optimiser step, mean over seeds with a ±1 std band.",
        "",
    ]
    if meta.get("failures"):
        lines += ["## Failed runs", ""] + [f"- `{k}`: {v}" for k, v in meta["failures"].items()] + [""]
    return "\n".join(lines)


def plot_curves(path: Path, sizes: AblationSizes, runs: dict[str, dict]) -> None:
    """``val_curves.png``: one panel per (fraction, stage), scratch vs pretrained."""
    os.environ.setdefault("MPLCONFIGDIR", str(Path(tempfile.gettempdir()) / "graspgen-matplotlib"))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fractions = list(sizes.fractions)
    fig, axes = plt.subplots(
        len(fractions), len(STAGES), figsize=(4.2 * len(STAGES), 3.2 * len(fractions)), squeeze=False, dpi=100
    )
    colours = {"scratch": "#d62728", "pretrained": "#1f77b4"}
    for i, fraction in enumerate(fractions):
        for j, stage in enumerate(STAGES):
            ax = axes[i][j]
            key = VAL_METRIC[stage]
            for init in ("scratch", "pretrained"):
                sel = _select(runs, kind="finetune", stage=stage, init=init, fraction=float(fraction), loss="full")
                curves = [{p["step"]: p.get(key) for p in r.get("curve", []) if p.get(key) is not None} for r in sel]
                steps = sorted(set().union(*curves)) if curves else []
                if not steps:
                    continue
                vals = np.array([[c.get(t, np.nan) for t in steps] for c in curves], dtype=float) * 100
                mean = np.nanmean(vals, axis=0)
                ax.plot(steps, mean, "-o", ms=3, color=colours[init], label=f"{_INIT_LABELS[init]} (n={len(sel)})")
                if len(sel) > 1:
                    std = np.nanstd(vals, axis=0, ddof=1)
                    ax.fill_between(steps, mean - std, mean + std, color=colours[init], alpha=0.2, lw=0)
            ax.set_title(f"{STAGE_CLASSES[stage]}, {fraction:.0%} data", fontsize=10)
            ax.set_xlabel("step", fontsize=9)
            ax.set_ylabel(f"{key} (cm)", fontsize=9)
            ax.grid(alpha=0.3)
            if ax.lines:
                ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:  # ends in path's suffix (.png): savefig picks the format from it
        fig.savefig(tmp)
    plt.close(fig)


def write_report(out: Path, sizes: AblationSizes, plan: list[RunSpec], runs: dict[str, dict], meta: dict) -> dict:
    """Write ``results.md``, ``results.json`` and ``val_curves.png`` into ``out``; returns the JSON."""
    out = Path(out)
    plot_curves(out / "val_curves.png", sizes, runs)
    report = {
        "meta": meta,
        "sizes": sizes.as_dict(),
        "plan": [p.as_dict() for p in plan],
        "missing": [p.name for p in plan if p.name not in runs],
        "summary": summarise(runs, sizes),
        "runs": [runs[p.name] for p in plan if p.name in runs],
    }
    write_json_atomic(out / "results.json", report)
    md = _markdown(sizes, plan, runs, meta)
    atomic_write_text(out / "results.md", md)
    return report
