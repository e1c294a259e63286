"""``graspgen synth [motions|grasps] --out DIR --size tiny|small|medium --seed N``.

Builds the built-in synthetic caches (a stand-in for GRAB/AMASS in demos and tests; see
docs/synthetic.md): ``motions`` writes the pretraining motion cache and fits the marker → joint
regressor on it (``<out>/motion/joint_regressor.npy``, what ``--regressor <out>/motion`` and
``GraspPipeline.from_checkpoints(..., regressor="<out>/motion")`` read), ``grasps`` the objects,
the grasp poses and the approach motions; without a part, both. Prints the build statistics as JSON.
"""

from __future__ import annotations

import argparse
import json


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "part", nargs="?", choices=("all", "motions", "grasps"), default="all", help="what to build (default: all)"
    )
    parser.add_argument(
        "--out",
        required=True,
        help="cache root folder (gets motion/ with joint_regressor.npy, grasp_pose/, grasp_motion/, objects/)",
    )
    parser.add_argument(
        "--size",
        choices=("tiny", "small", "medium"),
        default="small",
        help="tiny: tests (seconds); small: demo; medium: benchmarks",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (same seed → identical caches)")
    parser.add_argument("--overwrite", action="store_true", help="rebuild caches that are already finished")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    from graspgen.synthetic import build_synthetic

    parts = ("motions", "grasps") if args.part == "all" else (args.part,)
    stats = build_synthetic(
        args.out, size=args.size, seed=args.seed, parts=parts, progress=not args.no_progress, overwrite=args.overwrite
    )
    print(json.dumps(stats, indent=1))
    return 0
