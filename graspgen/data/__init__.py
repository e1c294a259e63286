"""Readers of the real datasets, streaming caches and LightningDataModules (docs/cache-format.md, docs/data.md).

The preprocessing drivers (:mod:`graspgen.data.preprocess`) and the dataset readers
(:mod:`graspgen.data.amass`, :mod:`graspgen.data.grab`) are imported from their modules.
"""

from graspgen.data.amass import SourceFileError
from graspgen.data.cache import (
    CacheFormatError,
    GraspPoseCache,
    GraspPoseCacheWriter,
    MotionCache,
    MotionCacheWriter,
    file_sha256,
    foot_contact_labels,
    object_seed,
    open_cache,
    read_manifest,
)
from graspgen.data.datamodules import (
    FramesDataModule,
    GraspMotionDataModule,
    GraspPoseDataModule,
    MotionClipsDataModule,
)
from graspgen.data.regressor import JointRegressor, MarkerToJoints, fit_joint_regressor

__all__ = [
    "CacheFormatError",
    "FramesDataModule",
    "GraspMotionDataModule",
    "GraspPoseCache",
    "GraspPoseCacheWriter",
    "GraspPoseDataModule",
    "JointRegressor",
    "MarkerToJoints",
    "MotionCache",
    "MotionCacheWriter",
    "MotionClipsDataModule",
    "SourceFileError",
    "file_sha256",
    "fit_joint_regressor",
    "foot_contact_labels",
    "object_seed",
    "open_cache",
    "read_manifest",
]
