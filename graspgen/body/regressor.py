"""Marker → joint linear map (docs/architecture.md, ``MarkerToJoints``).

``joints[j] = Σ_n W[j, n] · markers[n]`` with one ``(J, N)`` matrix shared by x, y and z. Every
row of ``W`` sums to one, so the map commutes with translations as well as rotations (it is
linear and coordinate-independent): moving or turning the markers moves or turns the joints the
same way.

This module is the map alone: :class:`JointRegressor` (the fitted matrix and its fit record, in
numpy), :class:`MarkerToJoints` (the matrix as a torch module) and
:func:`solve_joint_regressor` (the row-constrained least-squares solve from the normal
equations). Fitting it on a cache and its file next to the cache (``joint_regressor.npy``) are in
:mod:`graspgen.data.regressor`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

__all__ = ["JointRegressor", "MarkerToJoints", "solve_joint_regressor"]


@dataclass
class JointRegressor:
    """A fitted ``(J, N)`` marker → joint map.

    Attributes:
        weights: ``(J, N)`` float64, rows summing to 1.
        errors: ``{"<split>_mpjpe": mean joint error in m, "<split>_max": max joint error in m}``.
        rows: frames used for the fit.
        ridge: Tikhonov weight (relative to the mean diagonal of the normal matrix).
    """

    weights: np.ndarray
    errors: dict[str, float] = field(default_factory=dict)
    rows: int = 0
    ridge: float = 1e-8

    def __call__(self, markers: np.ndarray) -> np.ndarray:
        """``markers (..., N, 3)`` → ``joints (..., J, 3)``."""
        return np.einsum("jn,...nc->...jc", self.weights, markers)


class MarkerToJoints(nn.Module):
    """The regressor as a module: ``markers (..., N, 3)`` → ``joints (..., J, 3)``; weights are a buffer."""

    def __init__(self, weights: Tensor | np.ndarray) -> None:
        super().__init__()
        self.register_buffer("weights", torch.as_tensor(np.asarray(weights), dtype=torch.float32))

    def forward(self, markers: Tensor) -> Tensor:
        return torch.einsum("jn,...nc->...jc", self.weights.to(markers.dtype), markers)


def solve_joint_regressor(ata: np.ndarray, atb: np.ndarray, ridge: float = 1e-8) -> np.ndarray:
    """``W (J, N)`` with rows summing to 1 minimising ``‖A Wᵀ − b‖² + λ‖W‖²``, from the normal equations.

    Solves the equality-constrained system ``[[AᵀA + λI, 1], [1ᵀ, 0]] [w; μ] = [Aᵀb; 1]`` for all
    joints at once, with ``λ = ridge · trace(AᵀA) / N``.

    Args:
        ata: ``(N, N)`` ``AᵀA`` (A: the markers of every frame and coordinate, ``(R·3, N)``).
        atb: ``(N, J)`` ``Aᵀb`` (b: the joints, ``(R·3, J)``).
        ridge: Tikhonov weight relative to the mean diagonal of ``AᵀA``.
    """
    n, j = atb.shape
    lam = ridge * np.trace(ata) / n
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = ata + lam * np.eye(n)
    kkt[:n, n] = kkt[n, :n] = 1.0
    rhs = np.concatenate([atb, np.ones((1, j))])
    return np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n].T  # (J, N)
