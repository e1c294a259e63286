"""graspgen's own optimisers (the generate path does not touch torch.optim): Adam step for step
equal to torch.optim.Adam, and damped Gauss–Newton on least-squares problems with known minima."""

from __future__ import annotations

import pytest
import torch

from graspgen.fitting.optim import Adam, gauss_newton


@pytest.mark.parametrize("lr", [0.03, 0.5])
def test_adam_is_torchs_adam_bit_for_bit(lr):
    torch.manual_seed(0)
    a = torch.randn(6, 9, requires_grad=True)
    b = a.detach().clone().requires_grad_(True)
    ours, theirs = Adam([a], lr=lr), torch.optim.Adam([b], lr=lr, foreach=False)
    weights = torch.linspace(0.1, 3.0, 9)
    for _ in range(60):
        for p, opt in ((a, ours), (b, theirs)):
            opt.zero_grad()
            (weights * p.sin()).square().sum().backward()
            opt.step()
    assert torch.equal(a, b)


def test_adam_leaves_a_parameter_without_gradient_alone():
    a, frozen = torch.ones(3, requires_grad=True), torch.ones(2, requires_grad=True)
    opt = Adam([a, frozen], lr=0.1)
    a.sum().backward()
    opt.step()
    assert torch.equal(frozen, torch.ones(2)) and (a < 1).all()


def test_gauss_newton_finds_each_problems_own_minimum():
    # fit y = exp(k t) + c to samples of each problem's own (k, c)
    t = torch.linspace(0, 1, 20)
    truth = torch.tensor([[0.5, -1.0], [-2.0, 0.3], [1.5, 2.0]])
    y = torch.exp(truth[:, :1] * t) + truth[:, 1:]

    def residuals(x):
        return torch.exp(x[:, :1] * t) + x[:, 1:] - y

    x = gauss_newton(residuals, torch.zeros(3, 2), iterations=50)
    assert torch.allclose(x, truth, atol=1e-4)


def test_fit_betas_recovers_the_shape_of_a_body():
    from graspgen.body.procedural import ProceduralBody
    from graspgen.fitting import fit_betas

    body = ProceduralBody()
    truth = torch.tensor([[0.5, -0.3, 0.8, 0.2], [-1.0, 0.4, 0.0, -0.5]])
    joints = body.forward_angles(body.neutral_angles(2), betas=truth).joints
    assert torch.allclose(fit_betas(joints, body), truth, atol=0.03)
