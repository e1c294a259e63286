import numpy as np
import pytest
import smplx
import torch

from graspgen.body import MarkerSMPLX, SMPLXBody, SMPLXModelNotFoundError, body_forward, load_marker_set
from graspgen.body.smplx_body import smplx_full_pose, smplx_shape, smplx_shape_dirs
from graspgen.geometry import axis_angle_to_matrix


def params(b, num_betas=10, hand_dim=45, seed=0):
    g = torch.Generator().manual_seed(seed)

    def rnd(*shape, scale=0.3):
        return torch.randn(*shape, generator=g) * scale

    return dict(
        global_orient=rnd(b, 3),
        body_pose=rnd(b, 63),
        transl=rnd(b, 3, scale=1.0),
        betas=rnd(b, num_betas, scale=1.0),
        left_hand_pose=rnd(b, hand_dim),
        right_hand_pose=rnd(b, hand_dim),
        jaw_pose=rnd(b, 3),
        expression=rnd(b, 10),
    )


@pytest.mark.parametrize(
    "gender,use_pca,flat_hand_mean",
    [("neutral", False, True), ("male", True, False)],  # AMASS-style and GRAB-style hands
)
def test_matches_smplx_forward(smplx_model_dir, gender, use_pca, flat_hand_mean):
    b = 3
    body = SMPLXBody(smplx_model_dir, gender=gender, use_pca=use_pca, num_pca_comps=24, flat_hand_mean=flat_hand_mean)
    p = params(b, hand_dim=24 if use_pca else 45)
    ours = body(**p, return_vertices=True)
    ref_model = smplx.create(
        smplx_model_dir, "smplx", gender=gender, ext="npz", use_pca=use_pca, num_pca_comps=24,
        flat_hand_mean=flat_hand_mean, batch_size=b, num_betas=10, num_expression_coeffs=10,
    )  # fmt: skip
    ref = ref_model(**p)
    ids = load_marker_set("f15_p22").vertex_ids
    assert ours.joints.shape == (b, 22, 3) and ours.markers.shape == (b, 143, 3)
    torch.testing.assert_close(ours.vertices, ref.vertices, rtol=0, atol=1e-5)
    torch.testing.assert_close(ours.joints, ref.joints[:, :22], rtol=0, atol=1e-5)
    torch.testing.assert_close(ours.markers, ref.vertices[:, ids], rtol=0, atol=1e-5)


def test_accepts_any_batch_size_and_subject_template(smplx_model_dir):
    v_template = np.random.default_rng(1).random((10475, 3)).astype(np.float32)
    body = SMPLXBody(smplx_model_dir, v_template=v_template)
    for b in (1, 5):
        out = body(torch.zeros(b, 3), torch.zeros(b, 63))
        # zero pose, zero shape: markers are the template's vertices
        torch.testing.assert_close(
            out.markers, torch.from_numpy(v_template)[body.marker_set.vertex_ids].expand(b, -1, -1)
        )


def test_rigid_motion_of_the_root(smplx_model_dir):
    body = SMPLXBody(smplx_model_dir)
    p = params(2)
    p["global_orient"] = torch.zeros(2, 3)
    p["transl"] = torch.zeros(2, 3)
    base = body(**p)
    p["transl"] = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, -1.0]])
    moved = body(**p)
    torch.testing.assert_close(moved.markers - base.markers, p["transl"][:, None].expand(-1, 143, -1))
    torch.testing.assert_close(moved.joints - base.joints, p["transl"][:, None].expand(-1, 22, -1))


def test_environment_variable_and_flat_folder(smplx_model_dir, monkeypatch):
    monkeypatch.setenv("GRASPGEN_SMPLX_DIR", smplx_model_dir)
    assert SMPLXBody().model_path.name == "SMPLX_NEUTRAL.npz"
    assert SMPLXBody(f"{smplx_model_dir}/smplx", gender="female").model_path.name == "SMPLX_FEMALE.npz"


def test_missing_files_error_says_what_where_and_how(tmp_path, monkeypatch):
    monkeypatch.delenv("GRASPGEN_SMPLX_DIR", raising=False)
    with pytest.raises(SMPLXModelNotFoundError) as info:
        SMPLXBody(tmp_path, gender="male")
    msg = str(info.value)
    assert "SMPLX_MALE.npz" in msg and str(tmp_path / "smplx" / "SMPLX_MALE.npz") in msg
    assert "smpl-x.is.tue.mpg.de" in msg
    with pytest.raises(SMPLXModelNotFoundError, match="GRASPGEN_SMPLX_DIR"):
        SMPLXBody()
    with pytest.raises(ValueError, match="gender"):
        SMPLXBody(tmp_path, gender="robot")


def test_bad_pose_shape_is_named(smplx_model_dir):
    body = SMPLXBody(smplx_model_dir)
    with pytest.raises(ValueError, match=r"body_pose must be \(B, 63\)"):
        body(torch.zeros(2, 3), torch.zeros(2, 60))


def test_forward_rule_on_a_posed_body(smplx_model_dir):
    # Rotating the root about z by a turns the forward direction by a, whatever the model.
    body = SMPLXBody(smplx_model_dir)
    base = body(torch.zeros(1, 3), torch.zeros(1, 63))
    turned = body(torch.tensor([[0.0, 0.0, 0.7]]), torch.zeros(1, 63))
    f0, f1 = body_forward(base.joints)[0], body_forward(turned.joints)[0]
    torch.testing.assert_close(f1, axis_angle_to_matrix(torch.tensor([0.0, 0.0, 0.7])) @ f0, atol=1e-5, rtol=0)


@pytest.mark.parametrize("use_pca", [False, True])
def test_one_full_pose_assembly_for_both_backends(smplx_model_dir, use_pca):
    """root, body 1-21, jaw, eyes, hands: the (B, 165) pose both SMPLXBody and MarkerSMPLX skin."""
    body = SMPLXBody(smplx_model_dir, use_pca=use_pca, num_pca_comps=6)  # flat hands: pose_mean is zero
    b, hand = 2, 6 if use_pca else 45
    sizes = dict(global_orient=3, body_pose=63, jaw_pose=3, leye_pose=3, reye_pose=3)
    parts = {name: torch.full((b, n), float(i + 1)) for i, (name, n) in enumerate(sizes.items())}
    parts["left_hand_pose"], parts["right_hand_pose"] = torch.full((b, hand), 6.0), torch.full((b, hand), 7.0)
    pose = smplx_full_pose(body.smplx, b, **parts)
    lh, rh = parts["left_hand_pose"], parts["right_hand_pose"]
    if use_pca:
        lh, rh = lh @ body.smplx.left_hand_components, rh @ body.smplx.right_hand_components
    expected = torch.cat([*(parts[name] for name in sizes), lh, rh], dim=1)
    assert pose.shape == (b, 165)
    torch.testing.assert_close(pose, expected)
    torch.testing.assert_close(smplx_full_pose(MarkerSMPLX.from_body(body), b, **parts), pose)
    # omitted parts are zero
    zero = smplx_full_pose(body.smplx, b, parts["global_orient"], parts["body_pose"])
    assert zero[:, 66:].abs().max() == 0


def test_one_shape_vector_and_blend_shapes_for_both_backends(smplx_model_dir):
    """betas then expression, zeros where omitted, (num_betas,) betas shared by the batch; the
    blend shapes in the same order, the ones MarkerSMPLX keeps at the marker vertices."""
    body = SMPLXBody(smplx_model_dir)
    fast = MarkerSMPLX.from_body(body)
    betas, expression = torch.arange(10.0), torch.ones(3, 10)
    for model in (body.smplx, fast):
        shape = smplx_shape(model, 3, betas, expression)
        assert shape.shape == (3, 20)
        torch.testing.assert_close(shape, torch.cat([betas.expand(3, -1), expression], dim=-1))
        assert smplx_shape(model, 2).abs().max() == 0 and smplx_shape(model, 2).shape == (2, 20)
    dirs = smplx_shape_dirs(body.smplx)
    assert dirs.shape[-1] == 20
    torch.testing.assert_close(dirs[body.marker_set.vertex_ids.long()], fast.shapedirs)
