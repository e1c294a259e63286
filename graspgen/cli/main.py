"""The ``graspgen`` console script.

``graspgen fit|validate|test|predict ...`` is Lightning's ``LightningCLI`` in subclass mode:
``--model`` and ``--data`` take any LightningModule / LightningDataModule, by class name for
graspgen's own or by import path for yours. Every other subcommand is a tool registered in
:mod:`graspgen.cli.tools`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from graspgen.cli.tools import TOOLS

LIGHTNING_COMMANDS = {
    "fit": "train a model (LightningCLI)",
    "validate": "run one validation epoch (LightningCLI)",
    "test": "run the test loop (LightningCLI)",
    "predict": "run the predict loop (LightningCLI)",
}

# Importing these registers graspgen's modules and data modules with jsonargparse, so that
# `--model MaskedMarkerPretraining` resolves without an import path.
REGISTERED_PACKAGES = ("graspgen.data.datamodules", "graspgen.pretrain", "graspgen.stages")


def _top_level_help() -> str:
    width = max(len(n) for n in [*LIGHTNING_COMMANDS, *TOOLS])
    lines = [
        "usage: graspgen <command> [options]",
        "",
        "Whole-body grasping motion generation.",
        "",
        "training (LightningCLI; `graspgen fit --help` for the options):",
    ]
    lines += [f"  {name:<{width}}  {text}" for name, text in LIGHTNING_COMMANDS.items()]
    lines += ["", "tools (`graspgen <tool> --help`):"]
    lines += [f"  {name:<{width}}  {text}" for name, (_, text) in sorted(TOOLS.items())]
    lines += ["", "options:", "  -h, --help  show this message and exit", "  --version   print the version"]
    return "\n".join(lines)


def run_lightning_cli(args: Sequence[str]) -> None:
    """Run ``LightningCLI`` on ``args`` (e.g. ``["fit", "--config", "cfg.yaml"]``)."""
    from graspgen.cli.lightning import GraspgenLightningCLI

    for package in REGISTERED_PACKAGES:
        importlib.import_module(package)
    # LightningCLI parses sys.argv, and DDP re-launches the other ranks from it: it must hold the
    # LightningCLI arguments (also when main() is called from Python).
    saved, sys.argv = sys.argv, [sys.argv[0], *args]
    try:
        GraspgenLightningCLI()
    finally:
        sys.argv = saved


def run_tool(name: str, args: Sequence[str]) -> int:
    module_name, text = TOOLS[name]
    module = importlib.import_module(module_name)
    parser = argparse.ArgumentParser(prog=f"graspgen {name}", description=text)
    module.add_arguments(parser)
    return int(module.run(parser.parse_args(list(args))) or 0)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_top_level_help())
        return 0
    if argv[0] == "--version":
        from graspgen import __version__

        print(f"graspgen {__version__}")
        return 0
    command, rest = argv[0], argv[1:]
    if command in LIGHTNING_COMMANDS:
        run_lightning_cli([command, *rest])
        return 0
    if command in TOOLS:
        return run_tool(command, rest)
    print(f"graspgen: unknown command {command!r}\n\n{_top_level_help()}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
