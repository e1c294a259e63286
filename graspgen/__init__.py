"""graspgen: whole-body grasping motion generation.

``from graspgen import GraspPipeline`` is the entry point (see :mod:`graspgen.pipeline`); the
sub-packages show the architecture (docs/architecture.md).
"""

from __future__ import annotations

__version__ = "0.1.0"
__all__ = ["GraspMotion", "GraspObject", "GraspPipeline", "__version__"]


def __getattr__(name: str):
    # Imported on first use so that `import graspgen` (and `graspgen --help`) stays light.
    if name in ("GraspPipeline", "GraspMotion", "GraspObject"):
        from graspgen import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'graspgen' has no attribute {name!r}")
