"""graspgen's ``LightningCLI``: subclass mode, an offline default logger and checkpointing."""

from __future__ import annotations

from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI

__all__ = ["GraspgenLightningCLI", "DEFAULT_LOGGER"]

# CSV logs need no network and no extra package; examples/configs/logger/wandb.yaml swaps in W&B.
DEFAULT_LOGGER = {
    "class_path": "lightning.pytorch.loggers.CSVLogger",
    "init_args": {"save_dir": "lightning_logs", "name": "graspgen"},
}


class GraspgenLightningCLI(LightningCLI):
    """``LightningCLI`` with any LightningModule/LightningDataModule, ``--checkpoint.*`` options
    (``last.ckpt`` plus the best by ``val/loss``, which every graspgen module logs) and a config
    file that may be rewritten by a second run in the same folder."""

    def __init__(self, args=None, **kwargs) -> None:
        kwargs.setdefault("subclass_mode_model", True)
        kwargs.setdefault("subclass_mode_data", True)
        kwargs.setdefault("save_config_kwargs", {"overwrite": True})
        kwargs.setdefault("trainer_defaults", {"logger": DEFAULT_LOGGER})
        super().__init__(args=args, **kwargs)

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        parser.add_lightning_class_args(ModelCheckpoint, "checkpoint")
        parser.set_defaults(
            {
                "checkpoint.monitor": "val/loss",
                "checkpoint.mode": "min",
                "checkpoint.save_last": True,
                "checkpoint.save_top_k": 1,
                "checkpoint.filename": "best-{epoch}-{step}",
            }
        )

