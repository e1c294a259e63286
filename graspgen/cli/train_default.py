"""``graspgen train-default``: train the default pipeline on the built-in synthetic data
(:mod:`graspgen.models.training`; docs/default-model.md). Also ``make default-model``."""

from __future__ import annotations

import argparse
import dataclasses

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from graspgen.models.training import RECIPES

    parser.add_argument("--out", required=True, help="output folder (reused: a stopped run resumes there)")
    parser.add_argument("--recipe", default="cpu", choices=sorted(RECIPES), help="sizes and steps (default: cpu)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the data and the training (default: 0)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: the recipe's)")
    parser.add_argument("--data", default=None, help="an existing synthetic build of the recipe's size and seed")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars while the data is built")


def run(args: argparse.Namespace) -> int:
    from graspgen.models.training import RECIPES, train_default

    recipe = RECIPES[args.recipe]
    changes = {k: v for k, v in (("seed", args.seed), ("threads", args.threads)) if v is not None}
    if changes:
        recipe = dataclasses.replace(recipe, **changes)
    bundle = train_default(args.out, recipe, data=args.data, progress=not args.no_progress)
    print(f"bundle: {bundle}  (use it with `graspgen generate --checkpoints {bundle}`)")
    return 0
