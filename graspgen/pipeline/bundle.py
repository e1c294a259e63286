"""One folder that holds a whole pipeline: ``GraspPipeline.save(dir)`` / ``GraspPipeline.load(dir)``.

Layout (``graspgen-pipeline/1``)::

    dir/grasp_pose.ckpt      GraspPoseVAE      (weights + constructor arguments, weights_only)
    dir/infilling.ckpt       TemporalInfilling
    dir/liftup.ckpt          LiftUp
    dir/joint_regressor.npy  (22, 143) float32 marker → joint map
    dir/manifest.json        format, versions, stage classes, training data, settings, the body
                             reference of the plausibility checks, a standing body

The manifest is written last: a folder whose manifest is missing is not a finished bundle. A
folder with only the three checkpoints and the regressor (what ``graspgen demo`` wrote before
bundles existed) also loads.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch

from graspgen._files import atomic_path, atomic_write_text

__all__ = [
    "BUNDLE_FORMAT",
    "STAGE_FILES",
    "BundleError",
    "BundleHashError",
    "DEFAULT_BUNDLE",
    "default_bundle_dir",
    "save_bundle",
    "load_bundle",
    "sha256_files",
    "verify_hashes",
]

BUNDLE_FORMAT = "graspgen-pipeline/1"
# the shipped default model (graspgen.models; docs/default-model.md)
DEFAULT_BUNDLE = Path(__file__).resolve().parents[1] / "models" / "default"
STAGE_FILES = {"pose": "grasp_pose.ckpt", "infill": "infilling.ckpt", "liftup": "liftup.ckpt"}
REGRESSOR = "joint_regressor.npy"


class BundleError(ValueError):
    """A folder that is not a readable pipeline bundle."""


class BundleHashError(BundleError):
    """A file of a bundle whose sha256 is not the one its manifest records (changed or damaged)."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def default_bundle_dir() -> Path:
    """The shipped default bundle's folder (:data:`DEFAULT_BUNDLE`).

    Raises:
        FileNotFoundError: this installation has no default model (a source checkout where
            ``graspgen/models/default/`` was removed, or a wheel built without it).
    """
    if not (DEFAULT_BUNDLE / "manifest.json").is_file():
        raise FileNotFoundError(
            f"{DEFAULT_BUNDLE}: no default model in this installation (manifest.json missing); "
            "train one with `graspgen train-default --out DIR` and load DIR/bundle"
        )
    return DEFAULT_BUNDLE


def sha256_files(directory: str | os.PathLike, exclude: tuple[str, ...] = ()) -> dict[str, str]:
    """``{file name: sha256 hex}`` of the plain files directly in ``directory`` (sorted by name)."""
    d = Path(directory)
    return {p.name: _sha256(p) for p in sorted(d.iterdir()) if p.is_file() and p.name not in exclude}


def verify_hashes(directory: str | os.PathLike, expected: dict[str, str]) -> None:
    """Check every file named in ``expected`` (a manifest's ``sha256``) against its hash.

    Raises:
        BundleHashError: a file is missing or its sha256 differs (the message names it).
    """
    d = Path(directory)
    for name, digest in expected.items():
        path = d / name
        if not path.is_file():
            raise BundleHashError(f"{path}: missing (the manifest {d / 'manifest.json'} records its sha256)")
        actual = _sha256(path)
        if actual != digest:
            raise BundleHashError(
                f"{path}: sha256 {actual[:16]}… but {d / 'manifest.json'} key 'sha256' records {digest[:16]}… "
                "(the file was changed or damaged; reinstall graspgen or re-save the bundle)"
            )


def _atomic_npy(path: Path, array: np.ndarray) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.save(f, array)


def save_bundle(
    pipeline,
    directory: str | os.PathLike,
    training_data: dict | None = None,
    settings: dict | None = None,
    extra: dict | None = None,
    hashes: bool = False,
) -> Path:
    """Write ``pipeline`` into ``directory`` (created; files replaced atomically, manifest last).

    Args:
        training_data: what the stages were trained on (free-form, e.g. cache paths).
        settings: anything else worth keeping (training steps, seeds).
        extra: more top-level manifest keys (e.g. the default model's ``default_model`` record).
        hashes: record a sha256 of every file of the folder under the manifest's ``sha256``
            (:func:`load_bundle` then checks them).

    Raises:
        TypeError: a stage is not a graspgen stage (nothing to rebuild it from).
    """
    import graspgen
    from graspgen.nn.stages.checkpoints import lightning_version, save_stage_checkpoint, stage_class_path

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / "manifest.json").unlink(missing_ok=True)  # unfinished until the new manifest lands
    stages = {}
    for role, name in STAGE_FILES.items():
        module = getattr(pipeline, role)
        save_stage_checkpoint(module, d / name)
        stages[role] = {"class": stage_class_path(module), "file": name}  # a net names its stage
    weights = getattr(pipeline.marker_to_joints, "weights", None)
    if weights is None:
        raise TypeError(
            f"cannot save a marker→joint regressor of type {type(pipeline.marker_to_joints).__name__} (no .weights)"
        )
    _atomic_npy(d / REGRESSOR, weights.detach().cpu().float().numpy())
    if pipeline.standing_body is not None:
        standing = {"joints": pipeline.standing_body[0].tolist(), "markers": pipeline.standing_body[1].tolist()}
    else:
        standing = None
    manifest = {
        "format": BUNDLE_FORMAT,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "versions": {
            "graspgen": graspgen.__version__,
            "torch": torch.__version__,
            "lightning": lightning_version(),  # read without importing Lightning
            "python": platform.python_version(),
        },
        "stages": stages,
        "regressor": REGRESSOR,
        "training_data": training_data or {},
        "settings": {"blend_frames": pipeline.blend_frames, "fps": pipeline.fps, **(settings or {})},
        "reference": pipeline.reference.to_dict() if pipeline.reference is not None else None,
        "standing_body": standing,
        **(extra or {}),
    }
    if hashes:
        manifest["sha256"] = sha256_files(d, exclude=("manifest.json",))
    atomic_write_text(d / "manifest.json", json.dumps(manifest, indent=1))
    return d


def load_bundle(directory: str | os.PathLike, map_location: str | torch.device = "cpu", *, pipeline_cls):
    """Read a bundle (see the module docstring) into a :class:`graspgen.GraspPipeline`.

    ``pipeline_cls`` is the pipeline class to build (:meth:`GraspPipeline.load` passes its own
    class; this module does not import :mod:`graspgen.pipeline.pipeline`, which imports it).

    Raises:
        FileNotFoundError: no such folder, or a file of the bundle is missing.
        BundleError: a manifest of another format.
        graspgen.nn.stages.StageCheckpointError: a checkpoint of the wrong stage.
    """
    from graspgen.metrics.plausibility import BodyReference

    d = Path(directory)
    if not d.is_dir():
        raise FileNotFoundError(f"pipeline bundle {d}: no such folder")
    manifest = {}
    if (d / "manifest.json").is_file():
        try:
            manifest = json.loads((d / "manifest.json").read_text())
        except json.JSONDecodeError as e:
            raise BundleError(f"{d / 'manifest.json'}: not JSON ({e})") from e
        if manifest.get("format") != BUNDLE_FORMAT:
            raise BundleError(
                f"{d / 'manifest.json'}: key 'format' is {manifest.get('format')!r}, expected {BUNDLE_FORMAT!r}"
            )
    if manifest.get("sha256"):
        verify_hashes(d, manifest["sha256"])
    missing = [n for n in (*STAGE_FILES.values(), REGRESSOR) if not (d / n).is_file()]
    if missing:
        raise FileNotFoundError(
            f"pipeline bundle {d}: missing {', '.join(missing)} "
            f"(a bundle holds {', '.join([*STAGE_FILES.values(), REGRESSOR])})"
        )
    reference = BodyReference.from_dict(manifest["reference"]) if manifest.get("reference") else None
    standing = manifest.get("standing_body")
    standing_body = (torch.tensor(standing["joints"]), torch.tensor(standing["markers"])) if standing else None
    settings = manifest.get("settings", {})
    pipe = pipeline_cls.from_checkpoints(
        *(d / n for n in STAGE_FILES.values()),
        d / REGRESSOR,
        map_location=map_location,
        reference=reference,
        standing_body=standing_body,
        blend_frames=int(settings.get("blend_frames", 10)),
        fps=float(settings.get("fps", 30.0)),
    )
    pipe.info = {
        "bundle": str(d),
        "versions": manifest.get("versions", {}),
        "training_data": manifest.get("training_data", {}),
    }
    return pipe
