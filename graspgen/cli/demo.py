"""``graspgen demo``: the end-to-end path on the built-in data (interim: geometry + body core)."""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="demo_out", help="output folder")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    from graspgen.pipeline.demo import run_demo

    run_demo(out=args.out, seed=args.seed)
    return 0
