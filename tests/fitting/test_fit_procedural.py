"""fit_procedural on synthetic markers of the procedural body (random within-limit angles)."""

from __future__ import annotations

import pytest
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.fitting import MarkerInputError
from graspgen.fitting.procedural_fit import ProceduralFit, fit_procedural

# Stated tolerance (docs/bodies.md): mean marker error ≤ 1 cm, worst marker ≤ 3 cm, joints ≤ 1.5 cm.
MEAN_TOL, MAX_TOL, JOINT_TOL = 0.01, 0.03, 0.015


def _synthetic(seed: int, t: int = 8):
    g = torch.Generator().manual_seed(seed)
    body = ProceduralBody()
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    a0 = lo + (hi - lo) * (0.3 + 0.4 * torch.rand(52, 3, generator=g))
    a1 = lo + (hi - lo) * (0.3 + 0.4 * torch.rand(52, 3, generator=g))
    w = torch.linspace(0, 1, t)[:, None, None]
    angles = (1 - w) * a0 + w * a1  # a straight line between two within-limit poses stays within the limits
    assert body.within_limits(angles).all()
    angles[:, 0] = torch.tensor([0.0, 0.0, 1.0]) + torch.linspace(0, 0.5, t)[:, None] * torch.tensor([0.05, 0.05, 1.0])
    transl = torch.stack([torch.linspace(0, 0.4, t), torch.zeros(t), torch.zeros(t)], 1)
    betas = torch.tensor([0.5, -0.3, 0.2, 0.4])
    out = body.forward_angles(angles, transl, betas.expand(t, -1))
    return out.markers, out.joints


def test_recovers_synthetic_markers():
    markers, joints = _synthetic(0)
    fit = fit_procedural(markers)
    assert isinstance(fit, ProceduralFit) and not fit.batched
    error = (fit.markers[0] - markers).norm(dim=-1)
    assert float(error.mean()) <= MEAN_TOL and float(error.max()) <= MAX_TOL
    assert float((fit.joints[0] - joints).norm(dim=-1).mean()) <= JOINT_TOL
    assert ProceduralBody().within_limits(fit.angles[0])[:, 1:].all()
    v = fit.vertices(0)
    assert v.shape[0] == 8 and v.shape[-1] == 3 and fit.faces.max() < v.shape[1]


def test_bad_markers():
    with pytest.raises(MarkerInputError, match=r"got \(8, 22, 3\)"):
        fit_procedural(torch.zeros(8, 22, 3))
