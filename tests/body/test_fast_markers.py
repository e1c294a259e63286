"""The marker-only SMPL-X forward pass equals the ``smplx`` forward pass at the marker vertices."""

from __future__ import annotations

import numpy as np
import pytest
import smplx
import torch

from graspgen.body.fast_markers import MarkerSMPLX
from graspgen.body.markers import load_marker_set


def _params(b, hand_dim, seed=0):
    g = torch.Generator().manual_seed(seed)

    def rnd(*shape, scale=0.4):
        return torch.randn(*shape, generator=g) * scale

    return dict(
        global_orient=rnd(b, 3, scale=1.5),
        body_pose=rnd(b, 63),
        transl=rnd(b, 3, scale=1.0),
        betas=rnd(b, 10, scale=1.0),
        left_hand_pose=rnd(b, hand_dim),
        right_hand_pose=rnd(b, hand_dim),
        jaw_pose=rnd(b, 3),
        leye_pose=rnd(b, 3),
        reye_pose=rnd(b, 3),
        expression=rnd(b, 10),
    )


@pytest.mark.parametrize(
    "gender,use_pca,flat_hand_mean,template",
    [("neutral", False, True, False), ("female", True, False, True)],  # AMASS-style, GRAB-style
)
def test_matches_smplx(smplx_model_dir, gender, use_pca, flat_hand_mean, template):
    b = 4
    v_template = None
    if template:
        base = np.load(f"{smplx_model_dir}/smplx/SMPLX_{gender.upper()}.npz")["v_template"]
        v_template = (base + np.random.default_rng(3).normal(scale=0.01, size=base.shape)).astype(np.float32)
    extra = np.array([0, 5, 9000])
    fast = MarkerSMPLX(
        smplx_model_dir,
        gender=gender,
        use_pca=use_pca,
        num_pca_comps=24,
        flat_hand_mean=flat_hand_mean,
        v_template=v_template,
        vertex_ids=extra,
    )
    kwargs = {"v_template": torch.from_numpy(v_template)} if template else {}
    ref_model = smplx.create(
        smplx_model_dir, "smplx", gender=gender, ext="npz", use_pca=use_pca, num_pca_comps=24,
        flat_hand_mean=flat_hand_mean, batch_size=b, num_betas=10, num_expression_coeffs=10, **kwargs,
    )  # fmt: skip
    p = _params(b, 24 if use_pca else 45)
    with torch.no_grad():
        ours = fast(**p)
        ref = ref_model(**p)
    ids = load_marker_set("f15_p22").vertex_ids
    assert ours.markers.shape == (b, 143, 3) and ours.joints.shape == (b, 22, 3) and ours.vertices.shape == (b, 3, 3)
    torch.testing.assert_close(ours.markers, ref.vertices[:, ids], rtol=0, atol=1e-5)
    torch.testing.assert_close(ours.joints, ref.joints[:, :22], rtol=0, atol=1e-5)
    torch.testing.assert_close(ours.vertices, ref.vertices[:, extra], rtol=0, atol=1e-5)
    # The poses are not trivial: the markers moved far from the template.
    assert (ours.markers - fast.v_template[:143]).norm(dim=-1).mean() > 0.1


def test_defaults_and_batch_sizes(smplx_model_dir):
    fast = MarkerSMPLX(smplx_model_dir)
    for b in (1, 3):
        out = fast(torch.zeros(b, 3), torch.zeros(b, 63))
        torch.testing.assert_close(out.markers, fast.v_template.expand(b, -1, -1), atol=1e-6, rtol=0)
        assert out.vertices is None
    with pytest.raises(ValueError, match=r"body_pose must be \(B, 63\)"):
        fast(torch.zeros(2, 3), torch.zeros(2, 60))


def test_template_of_the_wrong_size_is_refused(smplx_model_dir):
    with pytest.raises(ValueError, match="v_template has 10000 vertices"):
        MarkerSMPLX(smplx_model_dir, v_template=np.zeros((10000, 3), np.float32))
