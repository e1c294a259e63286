"""Tiny stage checkpoints trained for a couple of steps on the tiny synthetic cache (once per module)."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

TINY_VAE = dict(dim=16, num_heads=2, encoder_depth=1, decoder_depth=1, object_centers=(32, 8), object_neighbors=8,
                refiner_dim=16, refiner_depth=1, refiner_heads=2)  # fmt: skip
TINY_INFILLING = dict(dim=16, depth=1, num_heads=2)
TINY_LIFTUP = dict(dim=16, depth=1, num_heads=2, decoder_depth=1)


def train_tiny_checkpoints(data: str, out: Path, steps: int = 2) -> dict[str, str]:
    """Train each stage for ``steps`` steps with a Lightning Trainer and save ``{pose,infill,liftup}.ckpt``."""
    import lightning as L

    from graspgen.data import FramesDataModule, GraspMotionDataModule, GraspPoseDataModule
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    logging.getLogger("lightning.pytorch").setLevel(logging.ERROR)
    L.seed_everything(0, verbose=False)
    out.mkdir(parents=True, exist_ok=True)
    jobs = {
        "pose": (GraspPoseVAE(**TINY_VAE), GraspPoseDataModule(data, batch_size=4)),
        # a large lr so that two steps move the infilling away from the linear interpolation it starts as
        "infill": (TemporalInfilling(**TINY_INFILLING, lr=1e-2), GraspMotionDataModule(data, batch_size=4)),
        "liftup": (LiftUp(**TINY_LIFTUP), FramesDataModule(data, batch_size=16)),
    }
    paths = {}
    for name, (module, dm) in jobs.items():
        trainer = L.Trainer(max_steps=steps, accelerator="cpu", devices=1, logger=False, enable_checkpointing=False,
                            enable_progress_bar=False, enable_model_summary=False, limit_val_batches=0,
                            num_sanity_val_steps=0, default_root_dir=str(out))  # fmt: skip
        trainer.fit(module, datamodule=dm)
        paths[name] = str(out / f"{name}.ckpt")
        trainer.save_checkpoint(paths[name])
    return paths


@pytest.fixture(scope="module")
def tiny_checkpoints(synthetic_cache_dir, tmp_path_factory) -> dict[str, str]:
    return train_tiny_checkpoints(synthetic_cache_dir, tmp_path_factory.mktemp("eval_ckpts"))
