"""``graspgen config``: the bundled LightningCLI configs (``graspgen/configs``), from an installed wheel.

``graspgen config`` lists them, ``graspgen config NAME`` prints one (``NAME`` as listed, e.g.
``stage_liftup_synthetic`` or ``logger/wandb``; a trailing ``.yaml`` is allowed) and
``--out FILE`` writes it to ``FILE`` instead, to edit and pass to ``graspgen fit --config FILE``.
"""

from __future__ import annotations

import argparse
import sys
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

__all__ = ["config_root", "list_configs", "read_config"]

SUFFIX = ".yaml"


def config_root() -> Traversable:
    """The folder of bundled configs: package data ``graspgen/configs``, or, in a source checkout
    where it is missing, the repository's ``examples/configs``."""
    packaged = resources.files("graspgen") / "configs"
    if packaged.is_dir():
        return packaged
    checkout = Path(__file__).resolve().parents[2] / "examples" / "configs"
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError("graspgen's bundled configs are missing (no graspgen/configs package data)")


def _walk(folder: Traversable, prefix: str = ""):
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.is_dir():
            yield from _walk(entry, f"{prefix}{entry.name}/")
        elif entry.name.endswith(SUFFIX):
            yield f"{prefix}{entry.name[: -len(SUFFIX)]}", entry


def list_configs() -> list[str]:
    """Names of the bundled configs (``logger/wandb``, ``stage_liftup_synthetic``, ...), sorted."""
    return sorted(name for name, _ in _walk(config_root()))


def read_config(name: str) -> str:
    """The text of bundled config ``name``.

    Raises:
        KeyError: no such config (the message lists the names).
    """
    key = name.removesuffix(SUFFIX).strip("/")
    for candidate, entry in _walk(config_root()):
        if candidate == key:
            return entry.read_text(encoding="utf-8")
    raise KeyError(f"no bundled config {name!r}; one of: {', '.join(list_configs())}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "List graspgen's bundled LightningCLI configs, or print one (NAME) or write it to a file (--out), "
        "to pass to `graspgen fit --config FILE`."
    )
    parser.add_argument("name", nargs="?", metavar="NAME", help="a config as listed (default: list them)")
    parser.add_argument("--out", metavar="FILE", help="write the config to FILE instead of printing it")


def run(args: argparse.Namespace) -> int:
    if args.name is None:
        if args.out:
            print("graspgen config: error: --out needs a NAME", file=sys.stderr)
            return 2
        for name in list_configs():
            print(name)
        return 0
    try:
        text = read_config(args.name)
    except KeyError as e:
        print(f"graspgen config: error: {e.args[0]}", file=sys.stderr)
        return 2
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
        print(f"wrote {out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
