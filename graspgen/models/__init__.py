"""The models that ship with graspgen, and the command that trains them (docs/default-model.md).

``graspgen/models/default/`` is a pipeline bundle trained by ``graspgen train-default``
(:mod:`graspgen.models.training`) on the built-in synthetic data only (no licensed asset);
:meth:`graspgen.GraspPipeline.default` loads it, checking the sha256 of every file against its
manifest. The pipeline finds it through :data:`graspgen.pipeline.bundle.DEFAULT_BUNDLE`, so the
inference path never imports this package (which sits above the pipeline, with the training).
"""

from __future__ import annotations

from graspgen.pipeline.bundle import DEFAULT_BUNDLE, default_bundle_dir, sha256_files, verify_hashes

__all__ = ["DEFAULT_BUNDLE", "default_bundle_dir", "sha256_files", "verify_hashes"]
