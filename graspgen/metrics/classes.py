"""torchmetrics wrappers of :mod:`graspgen.metrics.functional`.

Every state is a float64 sum (``dist_reduce_fx="sum"``), so a metric accumulated over batches, or
over processes under DDP, gives the same value as the functional form on all the data at once
(up to float64 rounding of the summation order). Definitions: docs/metrics.md.
"""

from __future__ import annotations

import torch
from torch import Tensor
from torchmetrics import Metric

from graspgen.metrics import functional as F

__all__ = [
    "ADE",
    "APD",
    "BodyObjectPenetration",
    "BoneLengthConsistency",
    "ContactRatio",
    "FootContact",
    "FootHeight",
    "FootSkating",
    "MinADE",
    "PSKL",
    "PenetrationDepth",
]


def _zeros(*shape: int) -> Tensor:
    return torch.zeros(shape, dtype=torch.float64)


class _SumMetric(Metric):
    """Shared settings: no gradients, full-state updates (all states are sums)."""

    is_differentiable = False
    full_state_update = False

    def _sum_state(self, name: str, *shape: int) -> None:
        self.add_state(name, default=_zeros(*shape), dist_reduce_fx="sum")


class APD(_SumMetric):
    """Average pairwise distance; ``update(samples (C, K, N, 3) or (K, N, 3))``; compute → metres."""

    higher_is_better = True

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._sum_state("apd_sum")
        self._sum_state("conditions")

    def update(self, samples: Tensor) -> None:
        if torch.is_tensor(samples) and samples.dim() == 3:
            samples = samples.unsqueeze(0)
        F._check("samples", samples, 4, "(C, K, N, 3) or (K, N, 3)")
        per_condition = F.apd_per_condition(samples)
        self.apd_sum += per_condition.sum()
        self.conditions += len(per_condition)

    def compute(self) -> Tensor:
        return self.apd_sum / self.conditions


class ADE(_SumMetric):
    """Average displacement error; ``update(pred, target)`` with ``(B, T, N, 3)`` each; → metres."""

    higher_is_better = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._sum_state("distance_sum")
        self._sum_state("count")

    def update(self, pred: Tensor, target: Tensor) -> None:
        distance = F.displacement_errors(pred, target)
        self.distance_sum += distance.sum()
        self.count += distance.numel()

    def compute(self) -> Tensor:
        return self.distance_sum / self.count


class MinADE(_SumMetric):
    """Best-of-K ADE; ``update(pred (B, K, T, N, 3), target (B, T, N, 3))``; → metres."""

    higher_is_better = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._sum_state("min_ade_sum")
        self._sum_state("sequences")

    def update(self, pred: Tensor, target: Tensor) -> None:
        per_sequence = F.min_ade_per_sequence(pred, target)
        self.min_ade_sum += per_sequence.sum()
        self.sequences += len(per_sequence)

    def compute(self) -> Tensor:
        return self.min_ade_sum / self.sequences


class PSKL(_SumMetric):
    """Power-spectrum KL in both directions; ``update(pred, target)`` with ``(B, T, J, 3)`` each.

    The summed power spectra and the target's per-series sums are the states, so the value over
    many batches equals :func:`graspgen.metrics.functional.pskl` on their concatenation.

    Args:
        num_frames: T of every sequence.
        num_joints: J (22 joints; 143 for markers).
        order: 0 positions, 1 velocities, 2 accelerations (default, PSKL-J).

    ``compute()`` → ``(kl_pred_to_gt, kl_gt_to_pred)``.
    """

    higher_is_better = False

    def __init__(self, num_frames: int = 61, num_joints: int = 22, order: int = 2, **kwargs) -> None:
        super().__init__(**kwargs)
        if num_frames <= order:
            raise ValueError(f"PSKL: need num_frames > order, got {num_frames} and {order}")
        self.num_frames, self.num_joints, self.order = num_frames, num_joints, order
        series, freqs = num_joints * 3, num_frames - order
        self._sum_state("power_pred", series, freqs)
        self._sum_state("power_target", series, freqs)
        self._sum_state("target_sum", series)
        self._sum_state("target_sq_sum", series)
        self._sum_state("count")

    def update(self, pred: Tensor, target: Tensor) -> None:
        F._check("pred", pred, 4, "(B, T, J, 3)")
        if pred.shape[1:3] != (self.num_frames, self.num_joints):
            raise ValueError(
                f"PSKL was built for (B, {self.num_frames}, {self.num_joints}, 3), got pred {tuple(pred.shape)}"
            )
        power_p, power_t, s, ss = F.pskl_spectra(pred, target, self.order)
        self.power_pred += power_p
        self.power_target += power_t
        self.target_sum += s
        self.target_sq_sum += ss
        self.count += target.shape[0] * (self.num_frames - self.order)

    def compute(self) -> tuple[Tensor, Tensor]:
        return F.pskl_from_spectra(self.power_pred, self.power_target, self.target_sum, self.target_sq_sum, self.count)


class FootSkating(_SumMetric):
    """Fraction of skating (sample, step, foot); ``update(feet (B, T, F, 3), floor_offsets=None)``
    (arguments as in :func:`~graspgen.metrics.functional.foot_skating`)."""

    higher_is_better = False

    def __init__(self, fps: float = 30.0, height: float = 0.05, speed: float = 0.075, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fps, self.height, self.speed = fps, height, speed
        self._sum_state("skating")
        self._sum_state("steps")

    def update(self, feet: Tensor, floor_offsets: Tensor | None = None) -> None:
        skating, total = F.foot_skating_counts(feet, self.fps, self.height, self.speed, floor_offsets)
        self.skating += skating
        self.steps += total

    def compute(self) -> Tensor:
        return self.skating / self.steps


class FootContact(_SumMetric):
    """How a motion's heels touch the floor; ``update(heels (B, T, F, 3))``; compute →
    ``{"contact": fraction of frames with a heel within 5 cm of the floor, "median_speed": the
    median horizontal heel speed (m/s, to the histogram's 1 mm/s), "steps": mean steps per
    sequence}`` (:func:`~graspgen.metrics.functional.heel_contact`,
    :func:`~graspgen.metrics.functional.foot_steps`). A gliding motion can be low and slow on
    average yet make no step; a lifted one can be slow and step but not touch the floor: read
    the three together with the skating."""

    higher_is_better = None

    def __init__(self, fps: float = 30.0, **kwargs) -> None:
        super().__init__(**kwargs)
        self.fps = fps
        self._sum_state("contact_frames")
        self._sum_state("frames")
        self._sum_state("steps")
        self._sum_state("sequences")
        self._sum_state("speed_counts", int(F.SPEED_HISTOGRAM_MAX / F.SPEED_BIN) + 1)

    def update(self, heels: Tensor) -> None:
        F._check("heels", heels, 4, "(B, T, F, 3)")
        frames = heels.shape[0] * heels.shape[1]
        self.contact_frames += F.heel_contact(heels).to(self.frames) * frames
        self.frames += frames
        self.steps += F.foot_steps(heels, self.fps).sum().to(self.steps)
        self.sequences += heels.shape[0]
        bins = (F.foot_speeds(heels, self.fps) / F.SPEED_BIN).long().clamp(0, len(self.speed_counts) - 1)
        self.speed_counts += torch.bincount(bins.flatten().cpu(), minlength=len(self.speed_counts)).to(
            self.speed_counts
        )

    def compute(self) -> dict[str, Tensor]:
        return {
            "contact": self.contact_frames / self.frames,
            "median_speed": F.median_from_histogram(self.speed_counts, F.SPEED_BIN),
            "steps": self.steps / self.sequences,
        }


class ContactRatio(_SumMetric):
    """Mean fraction of hand points in contact; ``update(points (B, P, 3), sdf)``; → fraction."""

    higher_is_better = True

    def __init__(self, threshold: float = 0.003, **kwargs) -> None:
        super().__init__(**kwargs)
        self.threshold = threshold
        self._sum_state("ratio_sum")
        self._sum_state("samples")

    def update(self, points: Tensor, sdf: F.SignedDistance) -> None:
        d = F.signed_distances(points, sdf)
        self.ratio_sum += (d.abs() < self.threshold).double().mean(-1).sum()
        self.samples += d.shape[0]

    def compute(self) -> Tensor:
        return self.ratio_sum / self.samples


class PenetrationDepth(_SumMetric):
    """Interpenetration; ``update(points (B, P, 3), sdf)``.

    ``compute()`` → dict of metres: ``depth`` (mean over samples of the summed depth, the reference
    convention), ``mean_depth`` (mean over samples of the per-point mean) and ``max_depth`` (mean
    over samples of the deepest point).
    """

    higher_is_better = False

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self._sum_state("depth_sum")
        self._sum_state("mean_depth_sum")
        self._sum_state("max_depth_sum")
        self._sum_state("samples")

    def update(self, points: Tensor, sdf: F.SignedDistance) -> None:
        depth = F.penetration_depths(points, sdf)  # (B, P)
        self.depth_sum += depth.sum()
        self.mean_depth_sum += depth.mean(-1).sum()
        self.max_depth_sum += depth.amax(-1).sum()
        self.samples += depth.shape[0]

    def compute(self) -> dict[str, Tensor]:
        return {
            "depth": self.depth_sum / self.samples,
            "mean_depth": self.mean_depth_sum / self.samples,
            "max_depth": self.max_depth_sum / self.samples,
        }


class FootHeight(_SumMetric):
    """Height of the lowest foot point per frame; ``update(feet (B, T, F, 3))``.

    ``compute()`` → dict: ``mean_height`` (metres, mean over all frames), ``floating`` and
    ``sinking`` (fractions of frames above ``floating`` / below ``sinking``); see
    :func:`graspgen.metrics.functional.mean_foot_height`.
    """

    higher_is_better = False

    def __init__(self, floating: float = F.FLOATING_HEIGHT, sinking: float = F.SINKING_HEIGHT, **kwargs) -> None:
        super().__init__(**kwargs)
        self.floating, self.sinking = floating, sinking
        self._sum_state("height_sum")
        self._sum_state("floating_frames")
        self._sum_state("sinking_frames")
        self._sum_state("frames")

    def update(self, feet: Tensor) -> None:
        h, f, s, n = F.foot_height_sums(feet, self.floating, self.sinking)
        self.height_sum += h
        self.floating_frames += f
        self.sinking_frames += s
        self.frames += n

    def compute(self) -> dict[str, Tensor]:
        return {
            "mean_height": self.height_sum / self.frames,
            "floating": self.floating_frames / self.frames,
            "sinking": self.sinking_frames / self.frames,
        }


class BodyObjectPenetration(_SumMetric):
    """Whole-body–object penetration over all frames; ``update(points (M, P, 3), sdf)`` with M =
    motions × frames (arguments as in :func:`graspgen.metrics.functional.body_object_penetration`).

    ``compute()`` → dict: ``depth`` (metres: summed over the points, mean over frames) and
    ``inside`` (mean count of points deeper than ``margin``).
    """

    higher_is_better = False

    def __init__(self, margin: float = F.INSIDE_MARGIN, **kwargs) -> None:
        super().__init__(**kwargs)
        self.margin = margin
        self._sum_state("depth_sum")
        self._sum_state("inside_sum")
        self._sum_state("frames")

    def update(self, points: Tensor, sdf: F.SignedDistance) -> None:
        depth, inside, m = F.body_penetration_sums(points, sdf, self.margin)
        self.depth_sum += depth
        self.inside_sum += inside
        self.frames += m

    def compute(self) -> dict[str, Tensor]:
        return {"depth": self.depth_sum / self.frames, "inside": self.inside_sum / self.frames}


class BoneLengthConsistency(_SumMetric):
    """Bone-length consistency over the motion; ``update(joints (B, T, J, 3))``.

    ``compute()`` → dict: ``std`` (metres, std over frames of each bone's length, mean over bones
    and motions) and ``max_deviation`` (fraction, mean over motions of the largest deviation from
    the first frame); see :func:`graspgen.metrics.functional.bone_length_consistency`.
    """

    higher_is_better = False

    def __init__(self, parents=None, short_bone: float = F.SHORT_BONE, **kwargs) -> None:
        super().__init__(**kwargs)
        self.parents, self.short_bone = parents, short_bone
        self._sum_state("std_sum")
        self._sum_state("deviation_sum")
        self._sum_state("bones")
        self._sum_state("motions")

    def update(self, joints: Tensor) -> None:
        std, dev, bones, b = F.bone_length_sums(joints, self.parents, self.short_bone)
        self.std_sum += std
        self.deviation_sum += dev
        self.bones += bones
        self.motions += b

    def compute(self) -> dict[str, Tensor]:
        return {"std": self.std_sum / self.bones, "max_deviation": self.deviation_sum / self.motions}
