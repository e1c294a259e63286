"""Known smooth SMPL-X motions on the random test model, their markers, and one cached fit."""

from __future__ import annotations

import contextlib
import io
from functools import cache

import numpy as np
import torch
from scipy.interpolate import CubicSpline

NUM_FRAMES = 12


def smooth_curves(rng: np.random.Generator, t: int, d: int, scale: float, knots: int = 4) -> np.ndarray:
    """``(t, d)`` smooth random curves: a cubic spline through ``knots`` N(0, scale²) knots."""
    kx = np.linspace(0, t - 1, knots)
    return CubicSpline(kx, rng.normal(0, scale, (knots, d)))(np.arange(t))


def true_params(t: int = NUM_FRAMES, seed: int = 0) -> dict[str, torch.Tensor]:
    """Small smooth body/hand poses (knees and elbows on their anatomical side), a turn and a walk."""
    rng = np.random.default_rng(seed)
    body = smooth_curves(rng, t, 63, 0.15)
    for i, s in ((52, 1.0), (55, -1.0), (9, -1.0), (12, -1.0)):
        body[:, i] = -s * np.abs(body[:, i])
    yaw = np.linspace(0, 0.8, t) + rng.normal(0, 0.1)
    p = {
        "global_orient": np.concatenate([smooth_curves(rng, t, 2, 0.1), yaw[:, None]], 1),
        "body_pose": body,
        "left_hand_pose": smooth_curves(rng, t, 45, 0.15),
        "right_hand_pose": smooth_curves(rng, t, 45, 0.15),
        "jaw_pose": smooth_curves(rng, t, 3, 0.05),
        "transl": np.stack(
            [np.linspace(0, 0.6, t), np.linspace(0, 0.3, t), 0.3 + 0.02 * np.sin(np.linspace(0, 3, t))], 1
        ),
    }
    out = {k: torch.tensor(v, dtype=torch.float32) for k, v in p.items()}
    out["betas"] = torch.tensor(rng.normal(0, 0.5, 10), dtype=torch.float32)
    return out


@cache
def marker_model(model_dir: str, gender: str = "neutral"):
    from graspgen.body import MarkerSMPLX

    with contextlib.redirect_stdout(io.StringIO()):
        return MarkerSMPLX(model_dir, gender=gender, use_pca=False, flat_hand_mean=True)


def true_motion(model_dir: str, t: int = NUM_FRAMES, seed: int = 0):
    """``params``, ``markers (T, 143, 3)`` and ``joints (T, 22, 3)`` of a known motion."""
    p = true_params(t, seed)
    with torch.no_grad():
        out = marker_model(model_dir)(**p)
    return p, out.markers, out.joints


@cache
def cached_fit(model_dir: str):
    """The fit of :func:`true_motion` (shared by the fitting and export tests)."""
    from graspgen.fitting import fit_smplx

    p, markers, joints = true_motion(model_dir)
    return p, markers, joints, fit_smplx(markers, model_dir)
