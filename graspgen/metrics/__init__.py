"""Evaluation metrics: pure functions in :mod:`graspgen.metrics.functional` and DDP-safe
torchmetrics classes (sum-reduced states). Definitions and units: docs/metrics.md."""

from graspgen.metrics import functional
from graspgen.metrics.classes import (
    ADE,
    APD,
    PSKL,
    BodyObjectPenetration,
    BoneLengthConsistency,
    ContactRatio,
    FootContact,
    FootHeight,
    FootSkating,
    MinADE,
    PenetrationDepth,
)

__all__ = [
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
    "functional",
]
