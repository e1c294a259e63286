"""graspgen's ``LightningCLI``: subclass mode, an offline default logger, checkpointing, and a
prediction writer for ``predict``."""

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
    (``last.ckpt`` plus the best by ``val/loss``, which every graspgen module logs), a config
    file that may be rewritten by a second run in the same folder, and for ``predict`` only
    ``--predictions.*`` options of the :class:`~graspgen.cli.predict.NpzPredictionWriter` (one
    ``predictions_<batch>.npz`` per batch in ``--predictions.output_dir``, default
    ``<trainer.default_root_dir>/predictions``)."""

    _building_subcommand: str | None = None

    def __init__(self, args=None, **kwargs) -> None:
        kwargs.setdefault("subclass_mode_model", True)
        kwargs.setdefault("subclass_mode_data", True)
        kwargs.setdefault("save_config_kwargs", {"overwrite": True})
        kwargs.setdefault("trainer_defaults", {"logger": DEFAULT_LOGGER})
        super().__init__(args=args, **kwargs)

    def _prepare_subcommand_parser(self, klass, subcommand: str, **kwargs) -> LightningArgumentParser:
        # remembered so that add_arguments_to_parser can add options to one subcommand only
        self._building_subcommand = subcommand
        try:
            return super()._prepare_subcommand_parser(klass, subcommand, **kwargs)
        finally:
            self._building_subcommand = None

    def add_arguments_to_parser(self, parser: LightningArgumentParser) -> None:
        if self._building_subcommand == "predict":
            from graspgen.cli.predict import NpzPredictionWriter

            parser.add_lightning_class_args(NpzPredictionWriter, "predictions")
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

