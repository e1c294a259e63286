"""Loss functions shared by pretraining and the stages (pure functions + one small module).

Time is always axis 1 of a motion tensor ``(B, T, J, 3)``: velocity and acceleration losses
difference **along time**, never along xyz (a bug of the reference code, docs/conventions.md#reference-bugs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, LEG_JOINTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set

__all__ = [
    "time_difference",
    "weighted_mse",
    "weighted_l1",
    "POINT_LOSSES",
    "masked_l1",
    "foot_contact_loss",
    "pelvis_token_weights",
    "right_hand_marker_weights",
    "InfillingLossTerms",
    "infilling_loss",
    "InfillingLoss",
]


def time_difference(x: Tensor, order: int = 1) -> Tensor:
    """``order``-th finite difference along time (axis 1): ``(B, T, ...)`` → ``(B, T − order, ...)``.

    ``order = 1`` is velocity per frame (``x[t+1] − x[t]``), ``order = 2`` acceleration
    (``x[t+2] − 2·x[t+1] + x[t]``).
    """
    if x.dim() < 2 or x.shape[1] <= order:
        raise ValueError(f"need (B, T, ...) with T > {order} for order-{order} differences, got {tuple(x.shape)}")
    for _ in range(order):
        x = x[:, 1:] - x[:, :-1]
    return x


def weighted_mse(pred: Tensor, target: Tensor, weights: Tensor | None = None) -> Tensor:
    """Point-weighted mean squared error over ``(..., N, D)`` tensors.

    ``Σ w_n (pred − target)² / (W · M · D)`` with ``W = Σ_n w_n`` and ``M`` the number of
    leading entries (e.g. ``B·T``); with all weights 1 it is the plain mean.

    Args:
        pred, target: ``(..., N, D)``.
        weights: ``(N,)`` non-negative point weights, or None for all ones.

    Returns:
        scalar.
    """
    return _weighted_mean((pred - target) ** 2, pred, target, weights)


def weighted_l1(pred: Tensor, target: Tensor, weights: Tensor | None = None) -> Tensor:
    """Point-weighted mean absolute error over ``(..., N, D)`` tensors (the paper's LiftUp loss).

    ``Σ w_n |pred − target| / (W · M · D)`` with ``W = Σ_n w_n`` and ``M`` the number of
    leading entries; with all weights 1 it is the plain mean absolute error.

    Args:
        pred, target: ``(..., N, D)``.
        weights: ``(N,)`` non-negative point weights, or None for all ones.

    Returns:
        scalar.
    """
    return _weighted_mean((pred - target).abs(), pred, target, weights)


def _weighted_mean(err: Tensor, pred: Tensor, target: Tensor, weights: Tensor | None) -> Tensor:
    if pred.shape != target.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and target {tuple(target.shape)} differ")
    if weights is None:
        return err.mean()
    if weights.shape != (pred.shape[-2],):
        raise ValueError(f"weights must be (N,) = ({pred.shape[-2]},), got {tuple(weights.shape)}")
    weights = weights.to(err.dtype)
    leading = err.numel() // (err.shape[-2] * err.shape[-1])
    return (err * weights[:, None]).sum() / (weights.sum() * leading * err.shape[-1])


#: The point-weighted losses a stage can train with, by name.
POINT_LOSSES = {"l1": weighted_l1, "mse": weighted_mse}


def masked_l1(pred: Tensor, target: Tensor, mask: Tensor | None = None) -> Tensor:
    """Mean absolute error over the masked points.

    Args:
        pred, target: ``(..., N, D)``.
        mask: ``(..., N)`` bool, True = counted; None counts every point.

    Returns:
        scalar: ``Σ_masked |pred − target| / (count · D)``; 0 (with a gradient path) if no
        point is masked.
    """
    if pred.shape != target.shape:
        raise ValueError(f"pred {tuple(pred.shape)} and target {tuple(target.shape)} differ")
    err = (pred - target).abs()
    if mask is None:
        return err.mean()
    if mask.shape != pred.shape[:-1] or mask.dtype != torch.bool:
        raise ValueError(f"mask must be bool {tuple(pred.shape[:-1])}, got {mask.dtype} {tuple(mask.shape)}")
    count = mask.sum()
    total = (err * mask.unsqueeze(-1)).sum()
    return total / (count.clamp(min=1) * pred.shape[-1])


def foot_contact_loss(joints: Tensor, foot_contact: Tensor, foot_joints: Sequence[int] = FOOT_JOINTS) -> Tensor:
    """Squared frame-to-frame displacement of the foot joints while they are in contact.

    A step ``t → t+1`` counts for a foot joint when it is in contact at both frames.

    Args:
        joints: ``(B, T, J, 3)`` global (not pelvis-relative) joints.
        foot_contact: ``(B, T, F)`` bool, one column per entry of ``foot_joints``.
        foot_joints: the ``F`` joint indices (default ankles and feet 7, 8, 10, 11).

    Returns:
        scalar: ``Σ gate·‖x[t+1] − x[t]‖² / max(Σ gate, 1)``.
    """
    foot_joints = list(foot_joints)
    if foot_contact.shape != (*joints.shape[:2], len(foot_joints)):
        raise ValueError(
            f"foot_contact must be (B, T, {len(foot_joints)}) for joints {tuple(joints.shape)}, "
            f"got {tuple(foot_contact.shape)}"
        )
    step = time_difference(joints[:, :, foot_joints])  # (B, T-1, F, 3)
    contact = foot_contact.bool()
    gate = (contact[:, 1:] & contact[:, :-1]).to(step.dtype)
    return ((step**2).sum(-1) * gate).sum() / gate.sum().clamp(min=1)


def pelvis_token_weights(
    num_joints: int = NUM_JOINTS,
    pelvis_token_weight: float = 5.0,
    leg_weight: float = 2.0,
    leg_joints: Sequence[int] = LEG_JOINTS,
) -> Tensor:
    """``(J + 1,)`` weights for the pelvis-token layout: token 0 (pelvis trajectory) gets
    ``pelvis_token_weight``, the leg joints (hips, knees, ankles, feet; token ``1 + j``)
    ``leg_weight``, every other token 1."""
    weights = torch.ones(num_joints + 1)
    weights[0] = pelvis_token_weight
    weights[[1 + j for j in leg_joints]] = leg_weight
    return weights


def right_hand_marker_weights(marker_set: str = "f15_p22", right_hand_weight: float = 3.0) -> Tensor:
    """``(N,)`` marker weights: the right-hand markers (64–78 and 121–142 in ``f15_p22``)
    get ``right_hand_weight``, the others 1."""
    markers = load_marker_set(marker_set)
    weights = torch.ones(len(markers))
    weights[markers.right_hand] = right_hand_weight
    return weights


@dataclass
class InfillingLossTerms:
    """The terms of :func:`infilling_loss` (all scalars); ``total`` is the weighted sum."""

    total: Tensor
    recon: Tensor
    vel: Tensor
    accel: Tensor
    pelvis: Tensor
    foot: Tensor

    def as_dict(self) -> dict[str, Tensor]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def infilling_loss(
    pred_tokens: Tensor,
    target_tokens: Tensor,
    foot_contact: Tensor | None = None,
    token_weights: Tensor | None = None,
    alpha: float = 0.6,
    beta: float = 0.1,
    gamma: float = 0.05,
    delta: float = 0.1,
    zeta: float = 0.15,
    foot_joints: Sequence[int] = FOOT_JOINTS,
) -> InfillingLossTerms:
    """``α·recon + β·vel + γ·accel + δ·pelvis + ζ·foot`` on pelvis-token clips (docs/conventions.md#reference-settings).

    - recon: :func:`weighted_mse` of the tokens with ``token_weights``;
    - vel / accel: the same on first / second differences along time;
    - pelvis: plain MSE of token 0 (the pelvis trajectory);
    - foot: :func:`foot_contact_loss` of the predicted global foot joints (token ``1 + j``
      plus the pelvis token) on contact frames; 0 when ``foot_contact`` is None.

    Args:
        pred_tokens, target_tokens: ``(B, T, J + 1, 3)``.
        foot_contact: ``(B, T, F)`` bool for ``foot_joints``, or None.
        token_weights: ``(J + 1,)`` (e.g. :func:`pelvis_token_weights`), or None for ones.
        alpha, beta, gamma, delta, zeta: term weights (reference 0.6, 0.1, 0.05, 0.1, 0.15).
        foot_joints: joint indices of the contact columns.

    Returns:
        :class:`InfillingLossTerms`.
    """
    if pred_tokens.dim() != 4 or pred_tokens.shape != target_tokens.shape:
        raise ValueError(
            f"expected pred and target tokens (B, T, J+1, 3) of one shape, got "
            f"{tuple(pred_tokens.shape)} and {tuple(target_tokens.shape)}"
        )
    recon = weighted_mse(pred_tokens, target_tokens, token_weights)
    vel = weighted_mse(time_difference(pred_tokens, 1), time_difference(target_tokens, 1), token_weights)
    accel = weighted_mse(time_difference(pred_tokens, 2), time_difference(target_tokens, 2), token_weights)
    pelvis = ((pred_tokens[:, :, 0] - target_tokens[:, :, 0]) ** 2).mean()
    if foot_contact is None:
        foot = pred_tokens.new_zeros(())
    else:
        feet = [1 + j for j in foot_joints]
        global_feet = pred_tokens[:, :, feet] + pred_tokens[:, :, :1]
        foot = foot_contact_loss(global_feet, foot_contact, range(len(feet)))
    total = alpha * recon + beta * vel + gamma * accel + delta * pelvis + zeta * foot
    return InfillingLossTerms(total, recon, vel, accel, pelvis, foot)


class InfillingLoss(nn.Module):
    """:func:`infilling_loss` with its weights fixed at construction (token weights as a buffer).

    Args:
        alpha, beta, gamma, delta, zeta: term weights.
        pelvis_token_weight, leg_weight: see :func:`pelvis_token_weights`.
        num_joints: ``J`` (tokens are ``J + 1``).
    """

    def __init__(
        self,
        alpha: float = 0.6,
        beta: float = 0.1,
        gamma: float = 0.05,
        delta: float = 0.1,
        zeta: float = 0.15,
        pelvis_token_weight: float = 5.0,
        leg_weight: float = 2.0,
        num_joints: int = NUM_JOINTS,
    ) -> None:
        super().__init__()
        self.weights = dict(alpha=alpha, beta=beta, gamma=gamma, delta=delta, zeta=zeta)
        self.register_buffer(
            "token_weights", pelvis_token_weights(num_joints, pelvis_token_weight, leg_weight), persistent=False
        )

    def forward(
        self, pred_tokens: Tensor, target_tokens: Tensor, foot_contact: Tensor | None = None
    ) -> InfillingLossTerms:
        """``(B, T, J + 1, 3)`` twice (+ ``(B, T, 4)`` bool contacts) → :class:`InfillingLossTerms`."""
        return infilling_loss(pred_tokens, target_tokens, foot_contact, self.token_weights, **self.weights)
