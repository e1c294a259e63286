"""Loss functions shared by pretraining and the stages (pure functions + one small module).

Time is always axis 1 of a motion tensor ``(B, T, J, 3)``: velocity and acceleration losses
difference **along time**, never along xyz (a bug of the reference code, docs/conventions.md#reference-bugs).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from graspgen.body.joints import FOOT_JOINTS, LEG_JOINTS, NUM_JOINTS
from graspgen.body.markers import load_marker_set
from graspgen.geometry.surface import marker_to_object_distance, object_to_marker_distance
from graspgen.nn.pretrained import init_config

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
    "kl_annealing_weight",
    "GraspPoseLossTerms",
    "GraspPoseLoss",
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

    The one place the reference weights are declared for both :class:`TemporalInfilling
    <graspgen.stages.TemporalInfilling>` and :class:`MotionDenoisingPretraining
    <graspgen.pretrain.MotionDenoisingPretraining>`, which take it injected (``loss=...``).

    Args:
        alpha, beta, gamma, delta, zeta: term weights (reference 0.6, 0.1, 0.05, 0.1, 0.15).
        pelvis_token_weight, leg_weight: see :func:`pelvis_token_weights` (reference 5, 2).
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
        config = init_config(locals())
        super().__init__()
        self.config = config  # the spec a stage or pretraining task saves for it
        self.num_joints = num_joints
        self.weights = dict(alpha=alpha, beta=beta, gamma=gamma, delta=delta, zeta=zeta)
        self.register_buffer(
            "token_weights", pelvis_token_weights(num_joints, pelvis_token_weight, leg_weight), persistent=False
        )

    def forward(
        self, pred_tokens: Tensor, target_tokens: Tensor, foot_contact: Tensor | None = None
    ) -> InfillingLossTerms:
        """``(B, T, J + 1, 3)`` twice (+ ``(B, T, 4)`` bool contacts) → :class:`InfillingLossTerms`."""
        return infilling_loss(pred_tokens, target_tokens, foot_contact, self.token_weights, **self.weights)


def kl_annealing_weight(epoch: int, kl_max: float = 0.5, kl_anneal_epochs: int = 100) -> float:
    """SAGA's KL weight ``min(kl_max·(epoch+1)/kl_anneal_epochs, kl_max)``.

    >>> [kl_annealing_weight(e, kl_max=0.5, kl_anneal_epochs=4) for e in range(5)]
    [0.125, 0.25, 0.375, 0.5, 0.5]
    """
    return min(kl_max * (epoch + 1) / max(kl_anneal_epochs, 1), kl_max)


@dataclass
class GraspPoseLossTerms:
    """The terms of :class:`GraspPoseLoss` (scalars); ``total`` is the weighted sum."""

    total: Tensor
    marker_l1: Tensor
    coarse_l1: Tensor
    object_contact_bce: Tensor
    marker_contact_bce: Tensor
    kl: Tensor
    kl_weight: Tensor
    consistency_marker: Tensor
    consistency_object: Tensor

    def as_dict(self) -> dict[str, Tensor]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class GraspPoseLoss(nn.Module):
    """The GraspPoseVAE's training loss (SAGA's terms), in the object frame.

    ``total = marker_weight·L1(m̂, m) + coarse_weight·L1(m̂_coarse, m)
    + object_contact_weight·BCE(ĉ_o, c_o) + marker_contact_weight·BCE(ĉ_m, c_m)
    + kl_weight(epoch)·KL + consistency_weight·(cons_m + cons_o)``

    - L1: :func:`weighted_l1` with finger and palm markers weighted ``hand_weight``;
    - BCE on logits with positive weights ``object_contact_pos_weight`` /
      ``marker_contact_pos_weight`` (contacts are rare);
    - KL of ``N(μ, σ²)`` to ``N(0, I)``, summed over the latent, mean over the batch, weighted by
      :func:`kl_annealing_weight` of the epoch;
    - consistency: ``mean(p̂ · |d̂ − d|)`` of the signed distances marker → object
      (:func:`graspgen.geometry.surface.marker_to_object_distance`) and object → marker, gated by
      the predicted contact probabilities ``p̂`` (detached, so the model cannot lower the term
      by predicting no contact).

    Args:
        marker_set: which markers are fingers and palm (``"f15_p22"``).
        hand_weight: L1 weight of finger and palm markers (3).
        object_contact_pos_weight, marker_contact_pos_weight: BCE positive weights (3, 5).
        marker_weight, coarse_weight, object_contact_weight, marker_contact_weight,
            consistency_weight: term weights (1, 0.5, 1, 1, 1); ``coarse_weight`` supervises the
            decoder's coarse body (deep supervision: a body-shaped coarse body gives the refiner
            a well-defined body frame).
        kl_max, kl_anneal_epochs: the KL annealing schedule (0.5 over 100 epochs).
    """

    def __init__(
        self,
        marker_set: str = "f15_p22",
        hand_weight: float = 3.0,
        object_contact_pos_weight: float = 3.0,
        marker_contact_pos_weight: float = 5.0,
        marker_weight: float = 1.0,
        coarse_weight: float = 0.5,
        object_contact_weight: float = 1.0,
        marker_contact_weight: float = 1.0,
        consistency_weight: float = 1.0,
        kl_max: float = 0.5,
        kl_anneal_epochs: int = 100,
    ) -> None:
        config = init_config(locals())
        super().__init__()
        self.config = config
        self.marker_set = marker_set
        markers = load_marker_set(marker_set)
        weights = torch.ones(len(markers))
        weights[markers.fingers] = hand_weight
        weights[markers.palm] = hand_weight
        self.register_buffer("marker_weights", weights, persistent=False)
        self.register_buffer("object_pos_weight", torch.tensor(float(object_contact_pos_weight)), persistent=False)
        self.register_buffer("marker_pos_weight", torch.tensor(float(marker_contact_pos_weight)), persistent=False)
        self.weights = dict(
            marker=marker_weight,
            coarse=coarse_weight,
            object_contact=object_contact_weight,
            marker_contact=marker_contact_weight,
            consistency=consistency_weight,
        )
        self.kl_max, self.kl_anneal_epochs = kl_max, kl_anneal_epochs

    def kl_weight(self, epoch: int) -> float:
        """The KL weight at ``epoch`` (:func:`kl_annealing_weight`)."""
        return kl_annealing_weight(epoch, self.kl_max, self.kl_anneal_epochs)

    def forward(
        self,
        markers: Tensor,
        coarse_markers: Tensor,
        marker_contact_logits: Tensor,
        object_contact_logits: Tensor,
        mu: Tensor,
        logvar: Tensor,
        target_markers: Tensor,
        target_marker_contact: Tensor,
        target_object_contact: Tensor,
        object_points: Tensor,
        object_normals: Tensor,
        epoch: int = 0,
    ) -> GraspPoseLossTerms:
        """Predictions vs ground truth of one batch → :class:`GraspPoseLossTerms`.

        Args:
            markers, coarse_markers: ``(B, N, 3)`` refined and coarse predicted markers.
            marker_contact_logits: ``(B, N)``; object_contact_logits: ``(B, P)``.
            mu, logvar: ``(B, latent)`` the posterior.
            target_markers: ``(B, N, 3)``; target_marker_contact: ``(B, N)``;
                target_object_contact: ``(B, P)`` (0/1, any dtype).
            object_points, object_normals: ``(B, P, 3)``.
            epoch: the training epoch (KL annealing).
        """
        marker_contact = target_marker_contact.to(markers.dtype)
        object_contact = target_object_contact.to(markers.dtype)
        marker_l1 = weighted_l1(markers, target_markers, self.marker_weights)
        coarse_l1 = weighted_l1(coarse_markers, target_markers, self.marker_weights)
        object_bce = F.binary_cross_entropy_with_logits(
            object_contact_logits, object_contact, pos_weight=self.object_pos_weight
        )
        marker_bce = F.binary_cross_entropy_with_logits(
            marker_contact_logits, marker_contact, pos_weight=self.marker_pos_weight
        )
        kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp()).sum(-1)).mean()

        gate_m = torch.sigmoid(marker_contact_logits).detach()
        gate_o = torch.sigmoid(object_contact_logits).detach()
        points, normals = object_points, object_normals
        with torch.no_grad():
            gt_m = marker_to_object_distance(target_markers, points, normals)
            gt_o = object_to_marker_distance(points, normals, target_markers)
        consistency_marker = (gate_m * (marker_to_object_distance(markers, points, normals) - gt_m).abs()).mean()
        consistency_object = (gate_o * (object_to_marker_distance(points, normals, markers) - gt_o).abs()).mean()

        w = self.weights
        kl_w = self.kl_weight(epoch)
        total = (
            w["marker"] * marker_l1
            + w["coarse"] * coarse_l1
            + w["object_contact"] * object_bce
            + w["marker_contact"] * marker_bce
            + kl_w * kl
            + w["consistency"] * (consistency_marker + consistency_object)
        )
        # on the loss device: NCCL syncs only GPU tensors
        kl_w = torch.tensor(kl_w, device=total.device)
        return GraspPoseLossTerms(
            total, marker_l1, coarse_l1, object_bce, marker_bce, kl, kl_w, consistency_marker, consistency_object
        )
