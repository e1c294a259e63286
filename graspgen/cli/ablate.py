"""``graspgen ablate --out ablation --size tiny|medium|gpu [--seeds N] [--data ROOT] [--jobs J]``.

The generalized-pretraining ablation (docs/ablation.md): pretrains each stage's backbone on the
synthetic motion cache, fine-tunes every stage from scratch and from it at 100 % and 10 % of the
grasping data over seeds, plus the infilling loss ablation, and writes ``results.md``,
``results.json`` and ``val_curves.png``. Resumable: finished runs (``<out>/runs/*.json``) are
skipped and the report is rebuilt from them.
"""

from __future__ import annotations

import argparse
import shlex

from graspgen.ablation.sizes import SIZES


def _fractions(text: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in text.split(","))
    if not values or any(not 0.0 < v <= 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"fractions must be in (0, 1], got {text!r}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="ablation", help="output folder (default: ablation/; rerun to resume)")
    parser.add_argument(
        "--size",
        choices=sorted(SIZES),
        default="medium",
        help="tiny: the test (≲ 1 min); medium: ≤ 60 min on 2 CPU cores (default); "
        "gpu: reference model sizes, many more steps",
    )
    parser.add_argument(
        "--data", default=None, help="synthetic cache root to use (default: <out>/data, built at the preset's size)"
    )
    parser.add_argument("--seeds", type=int, default=None, help="fine-tuning seeds 0..N-1 (default: the preset's, 3)")
    parser.add_argument(
        "--fractions", type=_fractions, default=None, help="comma-separated training fractions (default 1,0.1)"
    )
    parser.add_argument("--jobs", type=int, default=None, help="runs in parallel processes (default: the preset's)")
    parser.add_argument("--threads", type=int, default=None, help="torch threads per run (default: CPUs / jobs)")
    parser.add_argument(
        "--steps-scale", type=float, default=None, help="multiply every pretraining and fine-tuning step count"
    )
    parser.add_argument("--no-progress", action="store_true", help="no per-run lines or progress bars")


def _command_line(args: argparse.Namespace) -> str:
    """The command as a user would retype it (from the parsed options)."""
    words = ["graspgen", "ablate", "--out", args.out, "--size", args.size]
    for name in ("data", "seeds", "jobs", "threads", "steps_scale"):
        value = getattr(args, name)
        if value is not None:
            words += [f"--{name.replace('_', '-')}", str(value)]
    if args.fractions is not None:
        words += ["--fractions", ",".join(f"{f:g}" for f in args.fractions)]
    if args.no_progress:
        words.append("--no-progress")
    return " ".join(shlex.quote(w) for w in words)


def run(args: argparse.Namespace) -> int:
    from graspgen.ablation.runner import run_ablation
    from graspgen.ablation.sizes import sizes_for

    overrides = {"seeds": args.seeds, "fractions": args.fractions, "jobs": args.jobs}
    if args.seeds is not None and args.seeds < 1:
        raise SystemExit("graspgen ablate: --seeds must be >= 1")
    sizes = sizes_for(args.size, **overrides)
    if args.steps_scale is not None:
        import dataclasses

        fields = [f.name for f in dataclasses.fields(sizes) if f.name.endswith("_steps")]
        sizes = dataclasses.replace(sizes, **{k: max(1, round(getattr(sizes, k) * args.steps_scale)) for k in fields})
    command = _command_line(args)
    report = run_ablation(
        out=args.out, sizes=sizes, data=args.data, threads=args.threads, progress=not args.no_progress, command=command
    )
    return 1 if report["meta"]["failures"] else 0
