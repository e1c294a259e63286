"""The models that ship with graspgen, and the command that trains them (docs/default-model.md).

``graspgen/models/default/`` is a pipeline bundle trained by ``graspgen train-default`` on the
built-in synthetic data only (no licensed asset); :meth:`graspgen.GraspPipeline.default` loads it,
checking the sha256 of every file against its manifest.
"""

from __future__ import annotations

from pathlib import Path

from graspgen.pipeline.bundle import sha256_files, verify_hashes

__all__ = ["DEFAULT_BUNDLE", "default_bundle_dir", "sha256_files", "verify_hashes"]

DEFAULT_BUNDLE = Path(__file__).parent / "default"


def default_bundle_dir() -> Path:
    """The shipped default bundle's folder.

    Raises:
        FileNotFoundError: this installation has no default model (a source checkout where
            ``graspgen/models/default/`` was removed, or a wheel built without it).
    """
    if not (DEFAULT_BUNDLE / "manifest.json").is_file():
        raise FileNotFoundError(
            f"{DEFAULT_BUNDLE}: no default model in this installation (manifest.json missing); "
            "train one with `graspgen train-default --out DIR` and pass --checkpoints DIR/bundle"
        )
    return DEFAULT_BUNDLE
