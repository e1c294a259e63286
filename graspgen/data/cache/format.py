"""The cache format's constants (``docs/cache-format.md``) and :class:`CacheFormatError`.

Shared by the writers and the readers; nothing here needs the body models, so reading or writing a
cache loads neither them nor torch.
"""

from __future__ import annotations

import zlib

__all__ = [
    "FORMAT_VERSION",
    "NUM_MARKERS",
    "NUM_JOINTS",
    "NUM_OBJECT_POINTS",
    "MOTION_KINDS",
    "KINDS",
    "HOLDOUT_SPLIT",
    "SPLITS",
    "FOOT_CONTACT_MARKERS",
    "MARKER_SET_SIZES",
    "CacheFormatError",
    "marker_count",
    "object_seed",
]

FORMAT_VERSION = 1
NUM_MARKERS = 143
NUM_JOINTS = 22
NUM_OBJECT_POINTS = 2048
MOTION_KINDS = ("motion", "grasp_motion")
KINDS = ("motion", "grasp_motion", "grasp_pose")
# "holdout": written but selected by no default split (e.g. a train object's grasp by a motion-test
# subject, which is the end grasp of a test clip: kept out of the grasp VAE's training data).
HOLDOUT_SPLIT = "holdout"
SPLITS = ("train", "val", "test", HOLDOUT_SPLIT)
# Markers whose motion labels the contact of joints 7, 8, 10, 11 (left/right ankle, left/right foot),
# in the column order of foot_contact.npy.
FOOT_CONTACT_MARKERS = ("LHEL", "RHEL", "LTOE", "RTOE")
# Markers per frame of each marker set of the body package (load_marker_set; tests/data/test_cache.py
# checks they agree): the readers check the arrays against the manifest's marker_set without loading it.
MARKER_SET_SIZES = {"f15_p22": 143, "f0_p5": 79}


class CacheFormatError(ValueError):
    """A cache folder is missing a file, has the wrong kind, or an array has the wrong shape/dtype."""


def marker_count(marker_set: str) -> int:
    """Markers per frame of the marker set named ``marker_set``.

    Raises:
        KeyError: for an unknown name, listing the known ones (as ``load_marker_set`` does).
    """
    if marker_set not in MARKER_SET_SIZES:
        raise KeyError(f"unknown marker set {marker_set!r}; known: {sorted(MARKER_SET_SIZES)}")
    return MARKER_SET_SIZES[marker_set]


def object_seed(name: str) -> int:
    """The surface-sampling seed of an object: CRC32 of its name, so an object always gets the same points."""
    return zlib.crc32(name.encode("utf-8"))
