"""Marker → joint regressor: recovers a known linear map, is translation/rotation equivariant, round-trips."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspgen.data.cache import CacheFormatError, MotionCacheWriter
from graspgen.data.regressor import (
    JointRegressor,
    fit_and_save_regressor,
    fit_joint_regressor,
    load_marker_to_joints,
)


def _affine_weights(rng):
    w = rng.random((22, 143)) ** 4
    return w / w.sum(1, keepdims=True)  # rows sum to one


def _cache(tmp_path, weights, rng, noise=0.0):
    w = MotionCacheWriter(tmp_path / "motion", source="synthetic")
    for i, split in enumerate(("train", "train", "val")):
        markers = rng.normal(size=(60, 143, 3)).astype(np.float32)
        joints = np.einsum("jn,tnc->tjc", weights, markers) + noise * rng.normal(size=(60, 22, 3))
        w.add_sequence(f"s{i}", markers, joints.astype(np.float32), split=split)
    return w.finish()


def test_recovers_a_known_map(tmp_path):
    rng = np.random.default_rng(0)
    truth = _affine_weights(rng)
    path = _cache(tmp_path, truth, rng)
    reg = fit_joint_regressor(path, chunk=50)  # several chunks
    np.testing.assert_allclose(reg.weights, truth, atol=1e-4)
    np.testing.assert_allclose(reg.weights.sum(1), 1.0, atol=1e-10)
    assert reg.rows == 120 and reg.errors["train_mpjpe"] < 1e-5 and reg.errors["val_mpjpe"] < 1e-5


def test_equivariance_and_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    path = _cache(tmp_path, _affine_weights(rng), rng, noise=0.01)
    reg = fit_and_save_regressor(path)
    assert 0.003 < reg.errors["train_mpjpe"] < 0.03  # the noise cannot be fitted away
    module = load_marker_to_joints(path)
    markers = torch.randn(5, 143, 3)
    shift = torch.tensor([1.0, -2.0, 0.5])
    angle = torch.tensor(0.7)
    rot = torch.tensor([[angle.cos(), -angle.sin(), 0.0], [angle.sin(), angle.cos(), 0.0], [0.0, 0.0, 1.0]])
    base = module(markers)
    assert base.shape == (5, 22, 3)
    torch.testing.assert_close(module(markers @ rot.T + shift), base @ rot.T + shift, atol=1e-4, rtol=0)
    np.testing.assert_allclose(module.weights.numpy(), reg.weights, atol=1e-6)
    loaded = JointRegressor.load(path)
    assert loaded.errors == pytest.approx(reg.errors)
    np.testing.assert_allclose(loaded(markers.numpy().astype(np.float64)), base.numpy(), atol=1e-4)


def test_errors(tmp_path):
    rng = np.random.default_rng(2)
    path = _cache(tmp_path, _affine_weights(rng), rng)
    with pytest.raises(ValueError, match="no rows in splits"):
        fit_joint_regressor(path, splits=("test",))
    with pytest.raises(CacheFormatError, match="joint_regressor.npy: missing"):
        JointRegressor.load(path)
