"""Readers of the real datasets, streaming caches and LightningDataModules (docs/cache-format.md, docs/data.md).

The preprocessing drivers (:mod:`graspgen.data.preprocess`) and the dataset readers
(:mod:`graspgen.data.amass`, :mod:`graspgen.data.grab`) are imported from their modules.
"""

import importlib

# Imported on first use: the preprocessing workers import graspgen.data.* and must not pay for
# Lightning (the DataModules) on start-up.
_EXPORTS = {
    "SourceFileError": "graspgen.data.amass",
    **dict.fromkeys(
        ("CacheFormatError", "GraspPoseCache", "GraspPoseCacheWriter", "MotionCache", "MotionCacheWriter",
         "file_sha256", "object_seed", "open_cache", "read_manifest"),
        "graspgen.data.cache",
    ),
    "foot_contact_labels": "graspgen.data.labels",
    **dict.fromkeys(("FramesDataModule", "GraspMotionDataModule", "GraspPoseDataModule", "MotionClipsDataModule"),
                    "graspgen.data.datamodules"),
    **dict.fromkeys(("JointRegressor", "fit_joint_regressor"), "graspgen.data.regressor"),
    **dict.fromkeys(("ObjectTable", "load_object_table"), "graspgen.data.objects"),
}  # fmt: skip


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'graspgen.data' has no attribute {name!r}")


__all__ = [
    "CacheFormatError",
    "FramesDataModule",
    "GraspMotionDataModule",
    "GraspPoseCache",
    "GraspPoseCacheWriter",
    "GraspPoseDataModule",
    "JointRegressor",
    "MotionCache",
    "MotionCacheWriter",
    "MotionClipsDataModule",
    "ObjectTable",
    "SourceFileError",
    "file_sha256",
    "fit_joint_regressor",
    "foot_contact_labels",
    "load_object_table",
    "object_seed",
    "open_cache",
    "read_manifest",
]
