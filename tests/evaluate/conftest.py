"""Tiny stage checkpoints trained for a couple of steps on the tiny synthetic cache (once per module)."""

from __future__ import annotations

import pytest

from tests.fixtures.stages import train_tiny_checkpoints


@pytest.fixture(scope="module")
def tiny_checkpoints(synthetic_cache_dir, tmp_path_factory) -> dict[str, str]:
    return train_tiny_checkpoints(synthetic_cache_dir, tmp_path_factory.mktemp("eval_ckpts"))
