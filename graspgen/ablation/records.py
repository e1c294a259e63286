"""What the ablation's runner and its report share: the stages and their classes, the loss
variants, the validation metric of each stage, :class:`RunSpec` and writing a run's JSON record.

Both :mod:`graspgen.ablation.runner` (which re-exports these names) and
:mod:`graspgen.ablation.report` import from here, so neither imports the other's module to
get them (the runner imports the report; the report does not import the runner).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from graspgen.data.cache import atomic_write_json

__all__ = [
    "STAGES",
    "STAGE_CLASSES",
    "PRETRAINING_CLASSES",
    "LOSS_VARIANTS",
    "VAL_METRIC",
    "RunSpec",
    "write_json_atomic",
]

STAGES = ("grasp_pose", "infilling", "liftup")
STAGE_CLASSES = {"grasp_pose": "GraspPoseVAE", "infilling": "TemporalInfilling", "liftup": "LiftUp"}
PRETRAINING_CLASSES = {
    "grasp_pose": "MaskedMarkerPretraining",
    "infilling": "MotionDenoisingPretraining",
    "liftup": "LiftUpPretraining",
}
# the paper's Table "ablation" rows: (gamma = weight of L_acc, zeta = weight of L_foot) set to 0
LOSS_VARIANTS = {
    "full": {},
    "no_acc": {"gamma": 0.0},
    "no_foot": {"zeta": 0.0},
    "no_acc_foot": {"gamma": 0.0, "zeta": 0.0},
}
# the validation metric of each stage's curves (logged by the stage itself; metres)
VAL_METRIC = {"grasp_pose": "val/recon_ade", "infilling": "val/ade", "liftup": "val/ade"}


@dataclass(frozen=True)
class RunSpec:
    """One run of the plan.

    Attributes:
        kind: ``"pretrain"`` (one per stage, seed 0) or ``"finetune"``.
        stage: ``grasp_pose``, ``infilling`` or ``liftup``.
        init: ``"scratch"`` or ``"pretrained"`` (fine-tunes).
        fraction: fraction of the fine-tuning training split.
        seed: the run's seed (also the fraction subset's ``fraction_seed``).
        loss: an infilling loss variant of :data:`LOSS_VARIANTS` (``"full"`` elsewhere).
    """

    kind: str
    stage: str
    init: str = "scratch"
    fraction: float = 1.0
    seed: int = 0
    loss: str = "full"

    @property
    def name(self) -> str:
        if self.kind == "pretrain":
            return f"pretrain-{self.stage}"
        name = f"{self.stage}-{self.init}-f{round(self.fraction * 100):03d}-s{self.seed}"
        return name if self.loss == "full" else f"{name}-{self.loss}"

    @property
    def needs(self) -> str | None:
        """The pretraining run this one starts from."""
        return f"pretrain-{self.stage}" if self.kind == "finetune" and self.init == "pretrained" else None

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "name": self.name}


def write_json_atomic(path: Path, obj) -> None:
    """``obj`` as JSON at ``path`` (folders made), written atomically; NaN is refused."""
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(path, obj, allow_nan=False, default=_json_default)


def _json_default(x):
    if isinstance(x, tuple | set):
        return list(x)
    if hasattr(x, "item"):
        return x.item()
    return str(x)
