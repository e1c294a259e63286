"""Shared test set-up: no network, all caches in a temp dir, one thread per process."""

from __future__ import annotations

import os
import tempfile

_CACHE_ROOT = tempfile.mkdtemp(prefix="graspgen-test-cache-")
os.environ["WANDB_MODE"] = "disabled"
os.environ.setdefault("WANDB_DIR", os.path.join(_CACHE_ROOT, "wandb"))
os.environ.setdefault("WANDB_CACHE_DIR", os.path.join(_CACHE_ROOT, "wandb-cache"))
os.environ.setdefault("WANDB_CONFIG_DIR", os.path.join(_CACHE_ROOT, "wandb-config"))
os.environ["MPLCONFIGDIR"] = os.path.join(_CACHE_ROOT, "matplotlib")
os.environ["MPLBACKEND"] = "Agg"
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_CACHE_ROOT, "xdg"))
os.environ.pop("GRASPGEN_SMPLX_DIR", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

from tests.fixtures.smplx_model import write_test_smplx_model  # noqa: E402


@pytest.fixture(scope="session")
def smplx_model_dir(tmp_path_factory) -> str:
    """A folder in the real SMPL-X layout (``<dir>/smplx/SMPLX_{NEUTRAL,MALE,FEMALE}.npz``) with
    random-but-valid arrays; see :mod:`tests.fixtures.smplx_model`."""
    root = tmp_path_factory.mktemp("smplx_models")
    # The neutral model has 400 shape columns, the gendered ones the 20-column variant.
    for i, (gender, columns) in enumerate((("NEUTRAL", 400), ("MALE", 20), ("FEMALE", 20))):
        write_test_smplx_model(root / "smplx" / f"SMPLX_{gender}.npz", seed=i, num_shape_columns=columns)
    return str(root)


@pytest.fixture(scope="session")
def synthetic_cache_dir(tmp_path_factory) -> str:
    """The tiny built-in synthetic build (seed 0), made once per session: a cache root holding
    ``motion/``, ``grasp_motion/``, ``grasp_pose/`` and ``objects/`` (docs/synthetic.md)."""
    from graspgen.synthetic import build_synthetic

    root = tmp_path_factory.mktemp("synthetic_tiny")
    build_synthetic(root, size="tiny", seed=0, progress=False)
    return str(root)


@pytest.fixture(scope="session")
def tiny_bundle(synthetic_cache_dir, tmp_path_factory):
    """A pipeline bundle of two-step stages on the tiny cache, built once per session (tests only
    read it; copy it before changing anything)."""
    from tests.fixtures.stages import build_tiny_bundle

    return build_tiny_bundle(synthetic_cache_dir, tmp_path_factory.mktemp("tiny_bundle"))


@pytest.fixture(autouse=True)
def _seed_and_chdir(tmp_path, monkeypatch):
    """Each test starts seeded, inside its own temp dir (Lightning writes logs to cwd)."""
    torch.manual_seed(0)
    np.random.seed(0)
    monkeypatch.chdir(tmp_path)
