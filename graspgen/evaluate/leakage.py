"""Which test clips may the pipeline rows use? Not those whose end grasp the VAE has seen.

The grasp-pose cache splits its grasps by **object** (GRAB: held-out objects), the grasp-motion
cache its clips by **subject**, so a test clip's own end grasp can sit in the VAE's training
split. The pipeline rows sample the VAE for the clip's object and compare with the clip: if the
VAE saw that very grasp, in training or when its checkpoint was chosen on the val split, the row
measures memorisation. :func:`split_pipeline_clips` drops every
clip whose source sequence appears among the grasps of the VAE's training splits.

Matching (docs/metrics.md, "Evaluation harness"): a grasp record names its source sequence in
``sequence``; a clip record in ``name`` (the synthetic builder and GRAB's preprocessor use the same
string for both, e.g. ``synth_s9/can_00_grasp_0000_013`` or ``s1/apple_eat_1``) and, for files
read from a dataset, in ``source`` (``grab/s1/apple_eat_1.npz``). Keys are compared after removing
a ``.npz`` extension; a clip's ``source`` counts only when it names a file (it has an extension),
with its dataset prefix (``grab/``, ``amass/``) removed.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = ["DEFAULT_VAE_TRAIN_SPLITS", "clip_keys", "split_pipeline_clips", "training_sequences"]

#: The grasp-pose splits a GraspPoseVAE has seen: it trains on ``train`` and its checkpoint is
#: chosen on ``val`` (``GraspPoseDataModule``'s fit splits).
DEFAULT_VAE_TRAIN_SPLITS: tuple[str, ...] = ("train", "val")

_DATASET_PREFIXES = ("grab/", "amass/")


def _strip_ext(name: str) -> str:
    return name[:-4] if name.endswith(".npz") else name


def clip_keys(record: dict) -> set[str]:
    """The source-sequence names a grasp-motion clip record may be matched by."""
    keys = set()
    if record.get("name"):
        keys.add(_strip_ext(str(record["name"])))
    source = str(record.get("source") or "")
    if source and "." in source.rsplit("/", 1)[-1]:  # a file, not a generator tag ("synthetic/approach")
        for prefix in _DATASET_PREFIXES:
            if source.startswith(prefix):
                source = source[len(prefix) :]
                break
        keys.add(_strip_ext(source))
    return keys


def training_sequences(grasps: Iterable[dict], train_splits: Sequence[str] = DEFAULT_VAE_TRAIN_SPLITS) -> set[str]:
    """Source-sequence names of the grasp records whose ``split`` is one the VAE trains on."""
    splits = set(train_splits)
    return {_strip_ext(str(g["sequence"])) for g in grasps if g.get("split") in splits and g.get("sequence")}


def split_pipeline_clips(
    clips: Sequence[dict], grasps: Iterable[dict], train_splits: Sequence[str] = DEFAULT_VAE_TRAIN_SPLITS
) -> tuple[list[int], list[int]]:
    """Positions in ``clips`` that the pipeline rows may use, and those excluded as leaked.

    Args:
        clips: grasp-motion ``sequences.json`` records (the test clips, in evaluation order).
        grasps: grasp-pose ``grasps.json`` records.
        train_splits: the splits the VAE has seen (default ``("train", "val")``).

    Returns:
        ``(kept, excluded)``: ascending positions; a clip is excluded when one of its
        :func:`clip_keys` is a :func:`training_sequences` name.
    """
    seen = training_sequences(grasps, train_splits)
    kept, excluded = [], []
    for i, clip in enumerate(clips):
        (excluded if clip_keys(clip) & seen else kept).append(i)
    return kept, excluded
