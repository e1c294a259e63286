"""fit_smplx on the random SMPL-X test model: known smooth motions are recovered, the contact term
moves the hand onto the object, and bad input fails with clear errors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspgen.body import SMPLXModelNotFoundError
from graspgen.fitting import BodyFit, FitSchedule, GaussianPosePrior, MarkerInputError, fit_smplx
from graspgen.geometry.grid_sdf import GridSDF
from tests.fitting.truth import NUM_FRAMES, cached_fit, true_motion


def test_recovers_a_known_motion(smplx_model_dir):
    _, markers, joints, fit = cached_fit(smplx_model_dir)
    assert isinstance(fit, BodyFit) and not fit.batched
    assert fit.markers.shape == (1, NUM_FRAMES, 143, 3) and fit.joints.shape == (1, NUM_FRAMES, 22, 3)
    assert fit.body_pose.shape == (1, NUM_FRAMES, 63) and fit.right_hand_pose.shape == (1, NUM_FRAMES, 45)
    assert fit.betas.shape == (1, 10) and fit.marker_error.shape == (1, NUM_FRAMES)
    error = (fit.markers[0] - markers).norm(dim=-1)
    # the figures docs/bodies.md states for this test (measured: 0.11, 0.50, 0.14 cm)
    assert float(error.mean()) <= 0.004
    assert float(error.max()) <= 0.015
    assert float((fit.joints[0] - joints).norm(dim=-1).mean()) <= 0.005
    assert torch.allclose(fit.marker_error[0], error.mean(-1), atol=1e-6)
    assert torch.allclose(fit.max_marker_error[0], error.amax(-1), atol=1e-6)


def test_vertices_agree_with_the_fitted_markers(smplx_model_dir):
    _, _, _, fit = cached_fit(smplx_model_dir)
    v = fit.vertices(0, frames=[0, NUM_FRAMES - 1])
    assert v.shape == (2, 10475, 3)
    ids = fit.body_model().marker_vertex_ids
    assert torch.allclose(v[:, ids], fit.markers[0, [0, NUM_FRAMES - 1]], atol=1e-4)
    assert fit.faces.shape == (20908, 3)


def test_batch_warm_starts_the_next_sample(smplx_model_dir):
    _, markers, _ = true_motion(smplx_model_dir, t=6)
    shifted = markers + torch.tensor([0.01, 0.0, 0.0])
    fit = fit_smplx(
        torch.stack([markers, shifted]), smplx_model_dir, schedule=FitSchedule(full_iterations=100, warm_iterations=60)
    )
    assert fit.batched and fit.transl.shape == (2, 6, 3)
    assert fit.info["samples"][1]["warm_start"]
    assert float(fit.marker_error.mean()) < 0.01


def _ball_beside_the_hand(fit, markers, gap: float):
    """A ball whose surface is ``gap`` from the right palm's centre at the last frame, away from the body."""
    from graspgen.body import load_marker_set

    ms = load_marker_set("f15_p22")
    palm = ms.groups["right_palm"]
    last = markers[-1]
    centre = last[palm].mean(0)
    away = torch.nn.functional.normalize(centre - last.mean(0), dim=0)
    radius = 0.04
    ball_centre = centre + away * (radius + gap)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    mesh.apply_translation(ball_centre.numpy())
    contact = torch.zeros(143)
    contact[palm] = 0.9
    return mesh, contact, palm


def test_contact_term_pulls_the_hand_onto_the_object(smplx_model_dir):
    _, markers, _ = true_motion(smplx_model_dir, t=4)
    schedule = FitSchedule(body_iterations=20, full_iterations=120)
    plain = fit_smplx(markers, smplx_model_dir, schedule=schedule)
    mesh, contact, palm = _ball_beside_the_hand(plain, markers, gap=0.03)
    sdf = GridSDF.from_mesh(mesh, spacing=0.004)
    with_contact = fit_smplx(markers, smplx_model_dir, contact=contact, object_sdf=sdf, schedule=schedule)
    d_plain = sdf(plain.markers[0, -1, palm]).abs().mean()
    d_contact = sdf(with_contact.markers[0, -1, palm]).abs().mean()
    assert float(d_plain) > 0.02
    assert float(d_contact) < 0.5 * float(d_plain), (float(d_plain), float(d_contact))
    # Only the grasp frame is pulled: the first frame still (roughly) follows its markers.
    assert float(with_contact.marker_error[0, 0]) < float(plain.marker_error[0, 0]) + 0.01
    assert "contact" in with_contact.info["samples"][0]["terms"]


def test_gaussian_prior_fit_save_load(tmp_path):
    rng = np.random.default_rng(0)
    poses = rng.normal(0.1, 0.2, (500, 63))
    prior = GaussianPosePrior.fit(poses)
    assert torch.allclose(prior.mean, torch.tensor(poses.mean(0), dtype=torch.float32), atol=1e-5)
    path = prior.save(tmp_path / "prior.npz")
    again = GaussianPosePrior.load(path)
    x = torch.randn(3, 63)
    assert torch.allclose(again(x), prior(x))
    assert float(prior(prior.mean)) == pytest.approx(0.0, abs=1e-8)
    with pytest.raises(ValueError, match=r"\(N, 63\)"):
        GaussianPosePrior.fit(np.zeros((10, 5)))


def test_bad_input(smplx_model_dir, tmp_path):
    good = torch.zeros(4, 143, 3)
    with pytest.raises(MarkerInputError, match=r"\(T, 143, 3\) or \(K, T, 143, 3\).*got \(4, 79, 3\)"):
        fit_smplx(torch.zeros(4, 79, 3), smplx_model_dir)
    with pytest.raises(MarkerInputError, match="got \\(143, 3\\)"):
        fit_smplx(torch.zeros(143, 3), smplx_model_dir)
    bad = good.clone()
    bad[2, 5, 1] = float("nan")
    with pytest.raises(MarkerInputError, match=r"NaN or inf \(first at \(frame, marker\) index \(2, 5\)\)"):
        fit_smplx(bad, smplx_model_dir)
    with pytest.raises(SMPLXModelNotFoundError, match="SMPLX_NEUTRAL.npz"):
        fit_smplx(good, tmp_path / "no_models")
    with pytest.raises(ValueError, match="contact: expected"):
        fit_smplx(good, smplx_model_dir, contact=torch.zeros(10), object_sdf=lambda p: p[..., 0])
    with pytest.raises(ValueError, match="grasp_frames"):
        fit_smplx(good, smplx_model_dir, grasp_frames=[7])
