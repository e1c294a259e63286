"""The registry of ``graspgen`` tool subcommands (everything that is not fit/validate/test/predict).

Each entry maps a subcommand to ``(module, one-line help)``. The module defines
``add_arguments(parser: argparse.ArgumentParser)`` and ``run(args: argparse.Namespace) -> int``;
it is imported only when its subcommand runs, so ``graspgen --help`` stays fast.
"""

from __future__ import annotations

TOOLS: dict[str, tuple[str, str]] = {
    "demo": ("graspgen.cli.demo", "run the end-to-end demo on the built-in synthetic data"),
    "evaluate": ("graspgen.cli.evaluate", "the paper's grasp-pose and motion tables on a test split: evaluate --pose-ckpt P --infill-ckpt I --liftup-ckpt L --data DIR --out DIR"),
    "synth": ("graspgen.cli.synth", "build the built-in synthetic caches: synth [motions|grasps] --out DIR --size tiny|small|medium --seed N"),
    "preprocess": ("graspgen.cli.preprocess", "build caches from AMASS or GRAB: preprocess amass|grab --src DIR --smplx-dir DIR --out DIR"),
}
