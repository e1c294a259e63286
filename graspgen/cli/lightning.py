"""graspgen's ``LightningCLI``: subclass mode, an offline default logger, checkpointing, and a
prediction writer for ``predict``."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from lightning.pytorch.cli import LightningArgumentParser, LightningCLI

__all__ = ["GraspgenLightningCLI", "DEFAULT_LOGGER", "ROOT_LOGS"]

# CSV logs need no network and no extra package; examples/configs/logger/wandb.yaml swaps in W&B.
# ``ROOT_LOGS`` is a placeholder: before the trainer is built, GraspgenLightningCLI replaces it by
# ``<trainer.default_root_dir>/lightning_logs`` (the working directory when that is unset), so that
# runs of different configs (``runs/<config>``) keep their logs apart. A logger the user gives
# (another class, or ``--trainer.logger.init_args.save_dir DIR``) is left as it is.
ROOT_LOGS = "<trainer.default_root_dir>/lightning_logs"
DEFAULT_LOGGER = {
    "class_path": "lightning.pytorch.loggers.CSVLogger",
    "init_args": {"save_dir": ROOT_LOGS, "name": "graspgen"},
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

    def before_instantiate_classes(self) -> None:
        """Resolve the default logger's ``save_dir`` (``ROOT_LOGS``) against ``trainer.default_root_dir``."""
        super().before_instantiate_classes()
        config = self.config.get(self.subcommand) if self.subcommand else self.config
        trainer = config.get("trainer") if config is not None else None
        if trainer is None:
            return
        logger = trainer.get("logger")
        init_args = getattr(logger, "init_args", None) if logger is not None and not isinstance(logger, bool) else None
        if init_args is None or init_args.get("save_dir") != ROOT_LOGS:
            return
        root = trainer.get("default_root_dir") or os.getcwd()
        init_args["save_dir"] = str(Path(root) / "lightning_logs")

    def _parse_ckpt_path(self) -> None:
        """The model of ``--ckpt_path``: rebuilt from the checkpoint's hyperparameters
        (:meth:`_model_from_checkpoint`), without the ``backbone_ckpt`` a config names when the
        checkpoint records its backbone's spec — the model then gets that backbone and the
        checkpoint's weights replace its weights, so the pretraining file need not exist any more."""
        sub = self.config.get("subcommand")
        section = self.config.get(sub) if sub else None
        ckpt_path = section.get("ckpt_path") if section is not None else None
        if not (ckpt_path and Path(ckpt_path).is_file()):
            return super()._parse_ckpt_path()
        ckpt = _checkpoint_metadata(ckpt_path)
        self._model_from_checkpoint(sub, section, ckpt_path, ckpt)
        init_args = getattr(self.config[sub].get("model"), "init_args", None)
        backbone = dict(ckpt.get("hyper_parameters") or {}).get("backbone")
        if init_args is not None and init_args.get("backbone_ckpt") and isinstance(backbone, dict):
            init_args["backbone_ckpt"] = None

    def _model_from_checkpoint(self, sub: str, section, ckpt_path: str, ckpt: dict) -> None:
        """LightningCLI rebuilds the model from the checkpoint's hyperparameters, which in subclass
        mode must name the class (``_class_path``, stored by ``graspgen fit``). Checkpoints of a
        plain ``Trainer`` (the demo, your scripts) and of pipeline bundles do not: for them the
        class is the checkpoint's ``graspgen_stage`` (bundles) or the one ``--model`` names, and
        the checkpoint's hyperparameters replace that model's arguments."""
        hparams = dict(ckpt.get("hyper_parameters") or {})
        hparams.pop("_instantiator", None)
        if not hparams or "_class_path" in hparams:
            return super()._parse_ckpt_path()
        model = section.get("model")
        configured = getattr(model, "class_path", None) if model is not None else None
        stage = ckpt.get("graspgen_stage")
        class_path = f"graspgen.stages.{stage}" if stage else configured
        if class_path is None:
            return super()._parse_ckpt_path()
        if stage and configured and configured.rsplit(".", 1)[-1] != stage:
            sys.stderr.write(f"error: --ckpt_path {ckpt_path} is a {stage} checkpoint, but the model is {configured}\n")
            raise SystemExit(2)
        try:
            self.config = self.parser.parse_object(
                {sub: {"model": {"class_path": class_path, "init_args": hparams}}}, self.config
            )
        except SystemExit:
            sys.stderr.write(f"Parsing of ckpt_path hyperparameters failed ({ckpt_path} as {class_path})!\n")
            raise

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


def _checkpoint_metadata(path: str) -> dict:
    """A checkpoint's entries, read with ``weights_only=True`` and memory-mapped, so that looking at
    its hyperparameters does not read its tensors (a legacy non-zip file is read whole)."""
    try:
        ckpt = torch.load(path, weights_only=True, map_location="cpu", mmap=True)
    except RuntimeError:
        ckpt = torch.load(path, weights_only=True, map_location="cpu")
    return ckpt if isinstance(ckpt, dict) else {}
