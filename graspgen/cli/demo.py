"""``graspgen demo``: the end-to-end demo on the built-in synthetic data."""

from __future__ import annotations

import argparse

from graspgen.demo import DemoSettings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = DemoSettings()
    parser.add_argument("--out", default="demo_out", help="output folder (reused: finished steps are skipped)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", default=d.size, choices=("tiny", "small", "medium"), help="synthetic data size")
    parser.add_argument("--pose-steps", type=int, default=d.pose_steps)
    parser.add_argument("--infill-steps", type=int, default=d.infill_steps)
    parser.add_argument("--liftup-steps", type=int, default=d.liftup_steps)
    parser.add_argument("--batch-size", type=int, default=d.batch_size)
    parser.add_argument("--num-samples", type=int, default=d.num_samples, help="motions per test clip (K)")
    parser.add_argument(
        "--eval-num-samples",
        type=int,
        default=d.eval_num_samples,
        help="K of the evaluation's learned rows (best of K)",
    )
    parser.add_argument("--num-clips", type=int, default=d.num_clips, help="test clips to generate and render for")
    parser.add_argument("--eval-limit", type=int, default=d.eval_limit, help="test items per evaluation table (0: all)")
    parser.add_argument("--no-video", action="store_true", help="skip the MP4")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")


def run(args: argparse.Namespace) -> int:
    from graspgen.demo import run_demo

    settings = DemoSettings(
        size=args.size,
        pose_steps=args.pose_steps,
        infill_steps=args.infill_steps,
        liftup_steps=args.liftup_steps,
        batch_size=args.batch_size,
        num_samples=args.num_samples,
        eval_num_samples=args.eval_num_samples,
        num_clips=args.num_clips,
        eval_limit=args.eval_limit or None,
        video=not args.no_video,
    )
    run_demo(out=args.out, seed=args.seed, settings=settings, progress=not args.no_progress)
    return 0
