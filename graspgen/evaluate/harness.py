"""The evaluation harness behind ``graspgen evaluate``: the paper's two tables on a test split.

Grasp-pose table (needs a GraspPoseVAE): for every test grasp of the ``grasp_pose`` cache (held-out
objects), the object posed as in the cache is put in the object frame exactly as
:class:`graspgen.data.GraspPoseDataset` does, K grasps are sampled, and their right-hand markers
(the grasping hand, docs/conventions.md) are measured against the object's mesh (a
:class:`graspgen.geometry.MeshSDF` in the mesh frame; hand points are moved into it). Rows: the
model and the recorded (ground-truth) grasps; per object and overall.

Motion table (needs a TemporalInfilling; LiftUp adds the marker columns): for every test clip of
the ``grasp_motion`` cache, the model infills the motion between the clip's **ground-truth** start
and end joints and LiftUp lifts it to markers. Rows: the model, linear interpolation (joints and
lifted by the same LiftUp), LiftUp of the ground-truth joints, the ground truth itself (skating),
and — only when a GraspPoseVAE is also given — the full pipeline, where K grasp poses sampled for
the clip's object go through the marker→joint regressor to give the end poses.

The tables live in :mod:`graspgen.evaluate.grasp_table` and :mod:`graspgen.evaluate.motion_table`
(shared settings and stage loading in :mod:`graspgen.evaluate.common`); this module is the thin
entry :func:`run_evaluation` and keeps every public name importable from here.

All numbers come from :mod:`graspgen.metrics` (sum-reduced torchmetrics, so batching does not
change them). Results are deterministic for a seed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

# the private names are re-exported for callers of the former single-module harness
from graspgen.evaluate.common import (  # noqa: F401
    _SDF_CACHE,
    EvaluationError,
    EvaluationSettings,
    _bar,
    _float,
    _mesh_sdf,
    load_stage,
)
from graspgen.evaluate.grasp_table import _batches_by_object, evaluate_grasp_pose  # noqa: F401
from graspgen.evaluate.motion_table import (  # noqa: F401
    ALL_MOTION_COLUMNS,
    _body_distances,
    _MotionRow,
    _NoLift,
    _pruned_sdf,
    evaluate_motion,
    resolve_regressor,
    summarise_plausibility,
)

__all__ = [
    "ALL_MOTION_COLUMNS",
    "EvaluationError",
    "EvaluationInputs",
    "EvaluationSettings",
    "load_stage",
    "evaluate_grasp_pose",
    "evaluate_motion",
    "run_evaluation",
    "resolve_regressor",
    "summarise_plausibility",
]


@dataclass
class EvaluationInputs:
    """What ``graspgen evaluate`` was given (paths as strings; ``None`` = stage left out)."""

    data: str
    out: str
    pose_ckpt: str | None = None
    infill_ckpt: str | None = None
    liftup_ckpt: str | None = None
    regressor: str | None = None
    settings: EvaluationSettings = field(default_factory=EvaluationSettings)


def run_evaluation(inputs: EvaluationInputs) -> dict:
    """Load the given stages, compute the tables that they allow, write ``results.json`` and
    ``results.md`` into ``inputs.out`` atomically, and return the results dict.

    Raises:
        FileNotFoundError: a checkpoint, the data folder or a needed cache is missing.
        EvaluationError: no stage given, a wrong checkpoint, an empty test split.
    """
    from graspgen.data.cache import CacheFormatError, atomic_write_json, atomic_write_text
    from graspgen.data.datamodules import resolve_cache_dir
    from graspgen.evaluate.tables import render_markdown
    from graspgen.stages import GraspPoseVAE, LiftUp, TemporalInfilling

    s = inputs.settings
    if not (inputs.pose_ckpt or inputs.infill_ckpt):
        raise EvaluationError(
            "nothing to evaluate: give --pose-ckpt (grasp-pose table) and/or --infill-ckpt (motion table)"
        )
    root = Path(inputs.data)
    if not root.is_dir():
        raise FileNotFoundError(f"--data {root}: no such folder")

    def cache_dir(kind: str, flag: str) -> Path:
        try:
            return resolve_cache_dir(root, (kind,))
        except CacheFormatError as e:
            raise FileNotFoundError(f"--data {root}: {flag} needs a finished {kind} cache ({e})") from e

    # Resolve every input before the slow work, so a bad path fails at once.
    pose_dir = cache_dir("grasp_pose", "--pose-ckpt") if inputs.pose_ckpt else None
    motion_dir = cache_dir("grasp_motion", "--infill-ckpt") if inputs.infill_ckpt else None
    torch.manual_seed(s.seed)
    np.random.seed(s.seed)
    pose = load_stage(GraspPoseVAE, inputs.pose_ckpt, "--pose-ckpt", s.device) if inputs.pose_ckpt else None
    infill = (
        load_stage(TemporalInfilling, inputs.infill_ckpt, "--infill-ckpt", s.device) if inputs.infill_ckpt else None
    )
    liftup = load_stage(LiftUp, inputs.liftup_ckpt, "--liftup-ckpt", s.device) if inputs.liftup_ckpt else None

    skipped: dict[str, str] = {}
    regressor, regressor_source = resolve_regressor(root, inputs.regressor) if pose is not None else (None, None)
    grasp = evaluate_grasp_pose(pose, pose_dir, s, regressor) if pose is not None else None
    if grasp is None:
        skipped["grasp_pose"] = "no --pose-ckpt"
    motion = None
    if infill is not None:
        motion = evaluate_motion(infill, liftup, motion_dir, s, pose=pose, regressor=regressor, pose_dir=pose_dir)
        if liftup is None:
            skipped["motion_markers"] = "no --liftup-ckpt: joints-only rows"
    else:
        skipped["motion"] = "no --infill-ckpt"
    results = {
        "format": "graspgen-evaluation/1",
        "data": str(root),
        "checkpoints": {"pose": inputs.pose_ckpt, "infill": inputs.infill_ckpt, "liftup": inputs.liftup_ckpt},
        "regressor": regressor_source,
        "settings": asdict(s),
        "grasp_pose": grasp,
        "motion": motion,
        "skipped": skipped,
    }
    out = Path(inputs.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "results.json", results)
    atomic_write_text(out / "results.md", render_markdown(results))
    return results
