"""Streaming writers and memory-mapping readers for the caches of ``docs/cache-format.md``.

Three cache kinds share one folder layout: ``motion`` and ``grasp_motion`` (per-frame arrays of
concatenated sequences) and ``grasp_pose`` (per-grasp arrays plus per-object point clouds).

Writing (all writers, :mod:`~graspgen.data.cache.writers`):

* every array is appended to ``<name>.npy.partial`` (a fixed-size ``.npy`` header that is rewritten
  with the final row count at the end), every record list (``sequences.json`` ...) to a
  ``<name>.jsonl.partial`` (:mod:`~graspgen.data.cache.files`); peak memory is one sequence/grasp,
  not the dataset;
* :meth:`~CacheWriter.commit` records a finished *source* (e.g. one AMASS file) in ``progress.json``
  with the byte length of every partial file (:mod:`~graspgen.data.cache.resume`); a writer opened
  again on the same folder (``resume=True``) truncates the partial files back to the last commit and
  reports the committed sources through :meth:`~CacheWriter.is_done`, so the caller skips them and
  the result is byte-identical to an uninterrupted run;
* :meth:`~CacheWriter.finish` renames everything into place (``os.replace``) and writes
  ``manifest.json`` last.

Example::

    w = MotionCacheWriter("out/motion", source="amass")
    for path in files:
        if w.is_done(path):
            continue
        w.add_sequence("CMU/01/01_01", markers, joints, source=path, subject="01", gender="male", split="train")
        w.commit(path, sha256=file_sha256(path))
    w.finish(extra={"note": "..."})

Reading (:mod:`~graspgen.data.cache.readers`): :class:`MotionCache` (kinds ``motion`` and
``grasp_motion``) and :class:`GraspPoseCache` memory-map the arrays and check every shape against the
manifest; a malformed cache raises :class:`CacheFormatError` naming the file, the key and the
expected shape. :func:`open_cache` picks the reader from the manifest.

The format's constants live in :mod:`~graspgen.data.cache.format`; the foot-contact labels that
:meth:`MotionCacheWriter.add_sequence` computes by default are :mod:`graspgen.data.labels`.
"""

from graspgen.data.cache.files import atomic_write_json, atomic_write_text, file_sha256
from graspgen.data.cache.format import (
    FOOT_CONTACT_MARKERS,
    FORMAT_VERSION,
    HOLDOUT_SPLIT,
    KINDS,
    MARKER_SET_SIZES,
    MOTION_KINDS,
    NUM_JOINTS,
    NUM_MARKERS,
    NUM_OBJECT_POINTS,
    SPLITS,
    CacheFormatError,
    object_seed,
)
from graspgen.data.cache.readers import GraspPoseCache, MotionCache, open_cache, read_manifest
from graspgen.data.cache.writers import CacheWriter, GraspPoseCacheWriter, MotionCacheWriter

__all__ = [
    "FORMAT_VERSION",
    "NUM_MARKERS",
    "NUM_JOINTS",
    "NUM_OBJECT_POINTS",
    "FOOT_CONTACT_MARKERS",
    "MARKER_SET_SIZES",
    "MOTION_KINDS",
    "KINDS",
    "HOLDOUT_SPLIT",
    "SPLITS",
    "CacheFormatError",
    "CacheWriter",
    "MotionCacheWriter",
    "GraspPoseCacheWriter",
    "MotionCache",
    "GraspPoseCache",
    "open_cache",
    "read_manifest",
    "file_sha256",
    "object_seed",
    "atomic_write_text",
    "atomic_write_json",
]
