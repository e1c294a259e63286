"""Small optimisers for the generate path, written out so that generating never touches
``torch.optim``: every ``torch.optim`` optimiser imports ``torch._dynamo`` on its first call
(≈2 s of a 5-second ``graspgen generate``), for a guard only ``torch.compile`` needs.

- :class:`Adam` — Kingma & Ba's update, as ``torch.optim.Adam`` computes it for one tensor (no
  weight decay, no AMSGrad); tested step for step against it.
- :func:`gauss_newton` — damped Gauss–Newton (Levenberg–Marquardt) for small batched
  least-squares problems with a handful of parameters per problem (e.g. four body-shape
  parameters), the Jacobian by central differences.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import Tensor

__all__ = ["Adam", "gauss_newton"]


class Adam:
    """Adam over ``params`` (leaf tensors with ``requires_grad``).

    ``m ← β₁m + (1−β₁)g``, ``v ← β₂v + (1−β₂)g²``,
    ``p ← p − lr/(1−β₁ᵗ) · m / (√v/√(1−β₂ᵗ) + ε)``.
    """

    def __init__(self, params: Sequence[Tensor], lr: float = 1e-3, betas=(0.9, 0.999), eps: float = 1e-8) -> None:
        self.params = list(params)
        self.lr, (self.beta1, self.beta2), self.eps = float(lr), betas, float(eps)
        self.steps = 0
        self.exp_avg = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p) for p in self.params]

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self) -> None:
        self.steps += 1
        bias1 = 1 - self.beta1**self.steps
        bias2_sqrt = math.sqrt(1 - self.beta2**self.steps)
        for p, m, v in zip(self.params, self.exp_avg, self.exp_avg_sq):
            if p.grad is None:
                continue
            g = p.grad
            m.lerp_(g, 1 - self.beta1)
            v.mul_(self.beta2).addcmul_(g, g, value=1 - self.beta2)
            denom = (v.sqrt() / bias2_sqrt).add_(self.eps)
            p.addcdiv_(m, denom, value=-self.lr / bias1)


def gauss_newton(
    residuals: Callable[[Tensor], Tensor],
    x0: Tensor,
    iterations: int = 20,
    damping: float = 1e-3,
    step: float = 1e-4,
    tolerance: float = 1e-12,
) -> Tensor:
    """Minimise ``Σ residuals(x)²`` per problem by damped Gauss–Newton.

    Args:
        residuals: ``(B, N) → (B, R)``, each problem's residuals from its parameters (problems
            independent of each other).
        x0: ``(B, N)`` the starting point.
        iterations: at most this many steps; damping: the Levenberg–Marquardt ``λ`` (scaled by
            ``diag(JᵀJ)``, halved after a step that lowers the cost, ×10 and retried after one
            that does not); step: the central-difference step; tolerance: stop once no cost
            falls by more than this.

    Returns:
        ``(B, N)`` the parameters.
    """
    x = x0.detach().clone()
    b, n = x.shape
    lam = torch.full((b, 1, 1), damping, dtype=x.dtype, device=x.device)
    eye = torch.eye(n, dtype=x.dtype, device=x.device)
    with torch.no_grad():
        r = residuals(x)
        cost = r.square().sum(-1)
        for _ in range(iterations):
            cols = []
            for i in range(n):
                dx = torch.zeros_like(x)
                dx[:, i] = step
                cols.append((residuals(x + dx) - residuals(x - dx)) / (2 * step))
            jac = torch.stack(cols, -1)  # (B, R, N)
            jtj = jac.transpose(1, 2) @ jac
            grad = jac.transpose(1, 2) @ r[..., None]
            a = jtj + lam * (jtj * eye).clamp_min(1e-12)
            x_new = x - torch.linalg.solve(a, grad)[..., 0]
            r_new = residuals(x_new)
            cost_new = r_new.square().sum(-1)
            better = cost_new < cost
            gain = (cost - cost_new).clamp_min(0)
            x = torch.where(better[:, None], x_new, x)
            r = torch.where(better[:, None], r_new, r)
            cost = torch.where(better, cost_new, cost)
            lam = torch.where(better[:, None, None], lam * 0.5, lam * 10)
            if float(gain.max()) <= tolerance:
                break
    return x
