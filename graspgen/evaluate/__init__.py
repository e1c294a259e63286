"""The evaluation harness (``graspgen evaluate``): the paper's grasp-pose and motion tables with
their baseline rows, computed in one run from :mod:`graspgen.metrics` (docs/metrics.md,
"Evaluation harness")."""

from graspgen.evaluate.baselines import MotionCandidate, ground_truth, lifted, linear_baseline
from graspgen.evaluate.harness import (
    EvaluationError,
    EvaluationInputs,
    EvaluationSettings,
    evaluate_grasp_pose,
    evaluate_motion,
    load_stage,
    resolve_regressor,
    run_evaluation,
)
from graspgen.evaluate.leakage import split_pipeline_clips
from graspgen.evaluate.tables import markdown_table, render_markdown

__all__ = [
    "EvaluationError",
    "EvaluationInputs",
    "EvaluationSettings",
    "MotionCandidate",
    "evaluate_grasp_pose",
    "evaluate_motion",
    "ground_truth",
    "lifted",
    "linear_baseline",
    "load_stage",
    "markdown_table",
    "render_markdown",
    "resolve_regressor",
    "run_evaluation",
    "split_pipeline_clips",
]
