"""graspgen: whole-body grasping motion generation.

``from graspgen import GraspPipeline`` is the entry point (see :mod:`graspgen.pipeline`); the
sub-packages show the architecture (docs/architecture.md).
"""

from __future__ import annotations


def _version() -> str:
    # One source: pyproject.toml's `version`, from the installed metadata, or read from
    # pyproject.toml itself when graspgen runs from a source checkout that is not installed.
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("graspgen")
    except PackageNotFoundError:
        pass
    import re
    from pathlib import Path

    try:
        text = (Path(__file__).resolve().parent.parent / "pyproject.toml").read_text(encoding="utf-8")
    except OSError:
        return "0+unknown"
    match = re.search(r'^version\s*=\s*"([^"]+)"', text, re.MULTILINE)
    return match.group(1) if match else "0+unknown"


__version__ = _version()
__all__ = ["GraspMotion", "GraspObject", "GraspPipeline", "__version__"]


def __getattr__(name: str):
    # Imported on first use so that `import graspgen` (and `graspgen --help`) stays light.
    if name in ("GraspPipeline", "GraspMotion", "GraspObject"):
        from graspgen import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'graspgen' has no attribute {name!r}")
