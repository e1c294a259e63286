"""Evaluation metrics: pure functions in :mod:`graspgen.metrics.functional` and DDP-safe
torchmetrics classes (sum-reduced states). Definitions and units: docs/metrics.md.

The classes are imported on first use: torchmetrics takes about a second to import (its audio
metrics pull in scipy.signal), and generating motions needs only the functions and
:mod:`graspgen.metrics.plausibility`.
"""

from graspgen.metrics import functional

_CLASSES = (
    "ADE",
    "APD",
    "PSKL",
    "BodyObjectPenetration",
    "BoneLengthConsistency",
    "ContactRatio",
    "FootContact",
    "FootHeight",
    "FootSkating",
    "MinADE",
    "PenetrationDepth",
)

__all__ = [*_CLASSES, "functional"]


def __getattr__(name: str):
    if name in _CLASSES:
        from graspgen.metrics import classes

        return getattr(classes, name)
    raise AttributeError(f"module 'graspgen.metrics' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
