"""The generalized-pretraining ablation on the built-in synthetic data (``graspgen ablate``,
``make ablation``; docs/ablation.md): every stage fine-tuned from scratch and from its pretrained
backbone, at 100 % and 10 % of the grasping data, over seeds, plus the infilling loss ablation."""

from graspgen.ablation.runner import LOSS_VARIANTS, STAGES, RunSpec, plan_runs, run_ablation
from graspgen.ablation.sizes import SIZES, AblationSizes, sizes_for

__all__ = ["AblationSizes", "LOSS_VARIANTS", "RunSpec", "SIZES", "STAGES", "plan_runs", "run_ablation", "sizes_for"]
