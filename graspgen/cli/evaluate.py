"""``graspgen evaluate``: the paper's grasp-pose and motion tables on a cache's test split."""

from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Evaluate trained stages on the test split of a cache root (grasp_pose/ + grasp_motion/, synthetic or GRAB). "
        "Writes OUT/results.json and OUT/results.md and prints the tables. Any stage may be left out: "
        "the grasp-pose table needs --pose-ckpt, the motion table --infill-ckpt (marker columns also --liftup-ckpt)."
    )
    parser.add_argument("--pose-ckpt", default=None, help="GraspPoseVAE checkpoint")
    parser.add_argument("--infill-ckpt", default=None, help="TemporalInfilling checkpoint")
    parser.add_argument("--liftup-ckpt", default=None, help="LiftUp checkpoint")
    parser.add_argument(
        "--data", required=True, help="cache root holding grasp_pose/ and grasp_motion/ (docs/cache-format.md)"
    )
    parser.add_argument("--out", required=True, help="output folder for results.json and results.md")
    parser.add_argument(
        "--num-samples", type=int, default=10,
        help="K grasps sampled per condition (default 10: the pipeline rows report the min-ADE over K, "
        "as SAGA's best of 10)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-size", type=int, default=8, help="conditions per forward pass")
    parser.add_argument(
        "--limit", type=int, default=None, help="only the first N test items of each table (quick runs)"
    )
    parser.add_argument("--device", default="cpu", help="cpu, cuda, cuda:1, ...")
    parser.add_argument(
        "--regressor",
        default=None,
        help="joint_regressor.npy (or its folder) for the pipeline rows; default: the cache's, else fitted in memory",
    )
    parser.add_argument(
        "--vae-train-splits", default="train,val",
        help="comma-separated grasp_pose splits the VAE has seen: trained on or chosen its checkpoint on (default "
        "train,val); test clips whose end grasp is in them are left out of the pipeline rows",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from graspgen.data.cache import CacheFormatError
    from graspgen.evaluate import (
        EvaluationError,
        EvaluationInputs,
        EvaluationSettings,
        render_markdown,
        run_evaluation,
    )

    try:
        settings = EvaluationSettings(
            num_samples=args.num_samples, seed=args.seed, batch_size=args.batch_size, limit=args.limit,
            device=args.device, progress=not args.no_progress,
            vae_train_splits=tuple(x.strip() for x in args.vae_train_splits.split(",") if x.strip()),
        )  # fmt: skip
        results = run_evaluation(
            EvaluationInputs(
                data=args.data, out=args.out, pose_ckpt=args.pose_ckpt, infill_ckpt=args.infill_ckpt,
                liftup_ckpt=args.liftup_ckpt, regressor=args.regressor, settings=settings,
            )
        )  # fmt: skip
    except (FileNotFoundError, EvaluationError, CacheFormatError) as e:
        print(f"graspgen evaluate: error: {e}", file=sys.stderr)
        return 2
    print(render_markdown(results))
    print(f"wrote {args.out}/results.json and {args.out}/results.md")
    return 0
