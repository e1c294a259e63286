"""The registry of ``graspgen`` tool subcommands (everything that is not fit/validate/test/predict).

Each entry maps a subcommand to ``(module, one-line help)``. The module defines
``add_arguments(parser: argparse.ArgumentParser)`` and ``run(args: argparse.Namespace) -> int``;
it is imported only when its subcommand runs, so ``graspgen --help`` stays fast.
"""

from __future__ import annotations

TOOLS: dict[str, tuple[str, str]] = {
    "demo": ("graspgen.cli.demo", "the shipped model end to end: generate, render and check motions, unseen objects"),
    "demo-train": (
        "graspgen.cli.demo_train",
        "train the three stages briefly on the built-in synthetic data, then generate, render and evaluate",
    ),
    "ablate": (
        "graspgen.cli.ablate",
        "the generalized-pretraining ablation on the synthetic data: scratch vs pretrained per stage (results.md)",
    ),
    "generate": (
        "graspgen.cli.generate",
        "K grasping motions towards an object mesh from a start pose (motion.npz + pictures)",
    ),
    "render": ("graspgen.cli.render", "a picture (.png) or video (.gif/.mp4) of one sample of a motion file"),
    "view": (
        "graspgen.cli.view",
        "an interactive 3-D viewer of a motion file (or a dataset clip) in the browser; --html for a single file",
    ),
    "export": (
        "graspgen.cli.export",
        "a motion as an animation for other programs: glb (Blender, three.js), bvh, npz-amass (SMPL-X)",
    ),
    "evaluate": ("graspgen.cli.evaluate", "the paper's grasp-pose and motion tables, with baselines, on a test split"),
    "train-default": (
        "graspgen.cli.train_default",
        "train the default pipeline on the built-in synthetic data (seeded, resumable; the shipped model)",
    ),
    "synth": ("graspgen.cli.synth", "build the built-in synthetic caches (tiny|small|medium)"),
    "preprocess": ("graspgen.cli.preprocess", "build caches from your AMASS or GRAB download"),
    "config": ("graspgen.cli.config", "list the bundled LightningCLI configs, print one or write it to a file (--out)"),
    "fit-body": (
        "graspgen.cli.fit_body",
        "fit SMPL-X (or the procedural body) to generated markers: AMASS-layout .npz, .ply/.glb meshes",
    ),
}
