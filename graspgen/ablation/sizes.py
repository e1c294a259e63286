"""The sizes of the pretraining ablation (``graspgen ablate --size tiny|medium|gpu``): the data,
the model sizes and the optimiser steps of every stage, in one dataclass.

Scratch and pretrained runs of a stage are built from the same fields, so they differ only in
the initialisation of the backbone (see :mod:`graspgen.ablation.runner`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field

__all__ = ["AblationSizes", "SIZES", "sizes_for"]


@dataclass(frozen=True)
class AblationSizes:
    """Everything that sets the scale of an ablation run.

    Attributes:
        name: the preset (``tiny``, ``medium``, ``gpu``).
        data_size: the synthetic build (``graspgen synth --size``) used when ``--data`` is not given.
        seeds: fine-tuning seeds (0..seeds−1); pretraining uses seed 0 once per stage.
        fractions: fractions of the fine-tuning training split (1.0 and 0.1 in the paper's sense
            of "all" and "little" grasping data).
        batch_size: fine-tuning batch size; pretrain_batch_size: pretraining batch size.
        val_points: validations per fine-tuning run (the curves; one more at step 0).
        val_batches: validation batches per validation (val split).
        test_batches: test batches in the final test loop (``None``: the whole test split).
        pose_eval_conditions: test grasps (conditions) of the harness' grasp-pose evaluation
            (APD, contact, penetration; ``None``: all); pose_eval_samples: K per condition.
        pose_*: GraspPoseVAE sizes (``pose_refiner_*`` is the pretrained MaskedMarkerTransformer).
        infill_*: TemporalInfilling / MotionDenoisingPretraining backbone sizes.
        liftup_*: LiftUp / LiftUpPretraining backbone sizes.
        *_pretrain_steps, *_steps: optimiser steps of the pretraining and of each fine-tune.
        *_lr: AdamW/Adam learning rate of the fine-tunes (the same for scratch and pretrained);
        *_pretrain_lr: of the pretraining.
        jobs: runs in parallel processes (one torch thread each).
    """

    name: str = "medium"
    data_size: str = "medium"
    seeds: int = 3
    fractions: tuple[float, ...] = (1.0, 0.1)
    batch_size: int = 16
    pretrain_batch_size: int = 32
    val_points: int = 6
    val_batches: int = 4
    test_batches: int | None = None
    pose_eval_conditions: int | None = 64
    pose_eval_samples: int = 4
    # GraspPoseVAE
    pose_dim: int = 32
    pose_encoder_depth: int = 1
    pose_decoder_depth: int = 1
    pose_object_centers: tuple[int, int] = (64, 16)
    pose_object_neighbors: int = 16
    pose_attention_points: int = 128
    pose_refiner_dim: int = 32
    pose_refiner_depth: int = 2
    pose_refiner_heads: int = 4
    pose_kl_max: float = 0.005
    pose_marker_weight: float = 10.0
    pose_lr: float = 2e-3
    pose_pretrain_lr: float = 1e-3
    pose_pretrain_steps: int = 1500
    pose_steps: int = 200
    # TemporalInfilling
    infill_dim: int = 32
    infill_depth: int = 2
    infill_heads: int = 4
    infill_residual: bool = True
    infill_lr: float = 3e-4
    infill_pretrain_lr: float = 1e-3
    infill_pretrain_steps: int = 250
    infill_steps: int = 80
    # LiftUp
    liftup_dim: int = 32
    liftup_depth: int = 2
    liftup_heads: int = 4
    liftup_decoder_depth: int = 1
    liftup_lr: float = 2e-3
    liftup_pretrain_lr: float = 2e-3
    liftup_pretrain_steps: int = 2000
    liftup_steps: int = 400
    jobs: int = 2
    extra: dict = field(default_factory=dict, compare=False)

    def steps(self, stage: str) -> int:
        return int(getattr(self, {"grasp_pose": "pose", "infilling": "infill", "liftup": "liftup"}[stage] + "_steps"))

    def pretrain_steps(self, stage: str) -> int:
        return int(
            getattr(self, {"grasp_pose": "pose", "infilling": "infill", "liftup": "liftup"}[stage] + "_pretrain_steps")
        )

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.pop("extra")
        return d

    def fingerprint(self, stage: str | None = None, pretrain: bool = False) -> str:
        """A hash of what decides a run's result (not ``jobs``, ``seeds``, ``fractions``): a run
        JSON with another fingerprint is stale and is redone. With ``stage``, only the fields of
        that stage and the shared ones count; with ``pretrain``, only those of its pretraining
        (model sizes, pretraining steps, learning rate and batch size)."""
        d = self.as_dict()
        for k in ("name", "jobs", "seeds", "fractions", "data_size"):
            d.pop(k)
        prefixes = {"grasp_pose": "pose_", "infilling": "infill_", "liftup": "liftup_"}
        if stage is not None:
            others = tuple(p for s, p in prefixes.items() if s != stage)
            d = {k: v for k, v in d.items() if not k.startswith(others)}
        if stage is not None and pretrain:
            p = prefixes[stage]
            fine_tune_only = {"batch_size", "val_points", "val_batches", "test_batches", "pose_eval_conditions",
                              "pose_eval_samples", "pose_kl_max", "pose_marker_weight",
                              f"{p}steps", f"{p}lr"}  # fmt: skip
            d = {k: v for k, v in d.items() if k not in fine_tune_only}
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]


# tiny: the end-to-end test (≲ 60 s on the tiny synthetic build); medium: ≤ 60 min on 2 CPU
# cores (the default); gpu: reference model sizes (docs/conventions.md#reference-settings) and
# many more steps, for one GPU.
SIZES: dict[str, AblationSizes] = {
    "tiny": AblationSizes(
        name="tiny",
        data_size="tiny",
        seeds=1,
        batch_size=4,
        pretrain_batch_size=8,
        val_points=1,
        val_batches=1,
        test_batches=1,
        pose_eval_conditions=1,
        pose_eval_samples=2,
        pose_dim=16,
        pose_object_centers=(16, 8),
        pose_object_neighbors=8,
        pose_attention_points=16,
        pose_refiner_dim=16,
        pose_refiner_depth=1,
        pose_pretrain_steps=4,
        pose_steps=4,
        infill_dim=16,
        infill_depth=1,
        infill_pretrain_steps=4,
        infill_steps=4,
        liftup_dim=16,
        liftup_depth=1,
        liftup_pretrain_steps=4,
        liftup_steps=4,
        jobs=1,
    ),  # fmt: skip
    "medium": AblationSizes(),
    "gpu": AblationSizes(
        name="gpu",
        data_size="medium",
        batch_size=64,
        pretrain_batch_size=256,
        val_points=20,
        val_batches=16,
        test_batches=None,
        pose_eval_conditions=None,
        pose_eval_samples=8,
        pose_dim=64,
        pose_encoder_depth=2,
        pose_decoder_depth=2,
        pose_object_centers=(512, 128),
        pose_object_neighbors=32,
        pose_attention_points=512,
        pose_refiner_dim=64,
        pose_refiner_depth=6,
        pose_refiner_heads=4,
        pose_kl_max=0.05,
        pose_marker_weight=10.0,
        pose_lr=5e-4,
        pose_pretrain_lr=1e-3,
        pose_pretrain_steps=20000,
        pose_steps=6000,
        infill_dim=128,
        infill_depth=5,
        infill_heads=8,
        infill_lr=3e-4,
        infill_pretrain_lr=5e-4,
        infill_pretrain_steps=20000,
        infill_steps=4000,
        liftup_dim=64,
        liftup_depth=6,
        liftup_heads=4,
        liftup_decoder_depth=2,
        liftup_lr=5e-4,
        liftup_pretrain_lr=1e-3,
        liftup_pretrain_steps=20000,
        liftup_steps=6000,
        jobs=1,
    ),  # fmt: skip
}


def sizes_for(name: str, **overrides) -> AblationSizes:
    """The preset ``name`` with ``overrides`` (fields of :class:`AblationSizes`; ``None`` values
    are ignored)."""
    if name not in SIZES:
        raise ValueError(f"unknown ablation size {name!r}; expected one of {sorted(SIZES)}")
    changes = {k: v for k, v in overrides.items() if v is not None}
    unknown = set(changes) - {f.name for f in dataclasses.fields(AblationSizes)}
    if unknown:
        raise ValueError(f"unknown AblationSizes fields {sorted(unknown)}")
    return dataclasses.replace(SIZES[name], **changes)
