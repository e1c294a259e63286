"""BVH export read back by an independent reader (bvhio): every joint of every frame where the
procedural body's forward kinematics (or SMPL-X's) puts it, for both up axes, both units and every
rotation order; the header's structure; End Sites where the body's geometry says; bad input refused."""

from __future__ import annotations

import itertools
import re

import bvhio
import numpy as np
import pytest
import torch
from pyglm import glm
from SpatialTransform import Euler

from graspgen.body.joints import JOINT_NAMES, JOINT_PARENTS
from graspgen.body.procedural import ProceduralBody
from graspgen.export.bvh import (
    BVH_JOINT_ORDER,
    Y_UP,
    bvh_from_procedural,
    bvh_from_smplx,
    bvh_text,
    euler_channels,
    write_bvh,
)
from graspgen.pipeline.motion import GraspMotion

T = 10
FPS = 30.0


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


def random_params(body: ProceduralBody, t: int = T, seed: int = 0) -> dict[str, torch.Tensor]:
    """Angles uniform within the joint limits, a non-zero translation and a random shape (float64)."""
    g = torch.Generator().manual_seed(seed)
    lim = body.angle_limits.double()
    angles = lim[..., 0] + (lim[..., 1] - lim[..., 0]) * torch.rand(t, 52, 3, generator=g, dtype=torch.float64)
    transl = torch.tensor([0.7, -1.3, 0.05], dtype=torch.float64) + 0.2 * torch.randn(t, 3, generator=g).double()
    betas = torch.randn(4, generator=g).double().clamp(-2, 2)
    return {"angles": angles, "transl": transl, "betas": betas}


def fk(body: ProceduralBody, p: dict[str, torch.Tensor]):
    with torch.no_grad():
        return body.forward_angles(p["angles"], p["transl"], p["betas"].expand(len(p["angles"]), -1))


def read_world(path) -> dict[str, np.ndarray]:
    """``{joint name: (T, 3)}`` world positions per frame, as bvhio reads the file."""
    root = bvhio.readAsHierarchy(str(path))
    frames = bvhio.readAsBvh(str(path)).FrameCount
    out = {name: np.zeros((frames, 3)) for name in JOINT_NAMES}
    for f in range(frames):
        root.loadPose(f)
        for joint, _, _ in root.layout():
            p = joint.PositionWorld
            out[joint.Name][f] = (p.x, p.y, p.z)
    return out


def max_error(world: dict[str, np.ndarray], joints: np.ndarray, up: str, scale: float) -> float:
    """Largest distance (metres) between the file's joints and graspgen's ``joints (T, 22, 3)``."""
    expected = joints @ (Y_UP.T if up == "y" else np.eye(3)) * scale
    got = np.stack([world[name] for name in JOINT_NAMES], axis=1)
    return float(np.linalg.norm(got - expected, axis=-1).max() / scale)


def build_motion(body: ProceduralBody, k: int = 2, t: int = T, body_model="procedural") -> GraspMotion:
    """A GraspMotion as the pipeline stores it: float32 tensors, joints from the body's FK."""
    params = [random_params(body, t, seed) for seed in range(k)]
    joints = torch.stack([fk(body, p).joints for p in params]).float()
    markers = torch.stack([fk(body, p).markers for p in params]).float()
    body_params = {}
    if body_model == "procedural":
        body_params = {n: torch.stack([p[n] for p in params]).float() for n in ("angles", "transl", "betas")}
    return GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1].clone(), grasp_joints=joints[:, -1].clone(),
        marker_contact=torch.rand(k, 143), object_contact=torch.rand(k, 16), object_points=torch.rand(16, 3),
        start_joints=joints[:, 0].clone(), fps=FPS, body_model=body_model, body_params=body_params,
    )  # fmt: skip


# ---- round trips -------------------------------------------------------------------------------


@pytest.mark.parametrize("up", ["y", "z"])
@pytest.mark.parametrize("scale", [1.0, 100.0])
def test_every_joint_of_every_frame_reads_back_where_fk_puts_it(body, tmp_path, up, scale):
    p = random_params(body, seed=3)
    path = tmp_path / "m.bvh"
    path.write_text(bvh_from_procedural(p["angles"], p["transl"], p["betas"], FPS, up=up, scale=scale))
    error = max_error(read_world(path), fk(body, p).joints.numpy(), up, scale)
    assert error < 1e-4, f"max joint error {error * 1000:.4f} mm"


@pytest.mark.parametrize("order", ["".join(o) for o in itertools.permutations("XYZ")])
def test_every_rotation_order_reads_back(body, tmp_path, order):
    p = random_params(body, t=6, seed=4)
    path = tmp_path / f"{order}.bvh"
    path.write_text(bvh_from_procedural(p["angles"], p["transl"], p["betas"], FPS, rotation_order=order))
    assert f"CHANNELS 3 {' '.join(c + 'rotation' for c in order)}" in path.read_text()
    assert max_error(read_world(path), fk(body, p).joints.numpy(), "y", 1.0) < 1e-4


def test_write_bvh_of_a_saved_and_loaded_motion(body, tmp_path):
    motion = GraspMotion.load(build_motion(body).save(tmp_path / "motion.npz"))
    for k in range(motion.num_samples):
        path = write_bvh(tmp_path / f"sample_{k}.bvh", motion, k)
        assert max_error(read_world(path), motion.joints[k].double().numpy(), "y", 1.0) < 1e-4
        assert path.read_text() == bvh_text(motion, k)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["motion.npz", "sample_0.bvh", "sample_1.bvh"]  # no temp files


def test_z_up_zyx_channels_are_the_procedural_angles(body):
    """``Zrotation Yrotation Xrotation`` = (γ, β, α) of ``R = Rz(γ)·Ry(β)·Rx(α)``, verbatim in degrees."""
    p = random_params(body, seed=5)
    text = bvh_from_procedural(p["angles"], p["transl"], p["betas"], FPS, up="z")
    rows = np.array([line.split() for line in text.split("Frame Time:")[1].splitlines()[1:]], dtype=float)
    assert rows.shape == (T, 6 + 21 * 3)
    expected = np.degrees(p["angles"][:, list(BVH_JOINT_ORDER)].numpy()[..., ::-1]).reshape(T, -1)
    np.testing.assert_allclose(rows[:, 3:], expected, atol=0.51e-4)
    # the root position: rest pelvis height plus transl
    pelvis = p["transl"].numpy() + [0.0, 0.0, float(body.rest_pelvis_height(p["betas"][None].float()))]
    np.testing.assert_allclose(rows[:, :3], pelvis, atol=0.51e-6)


# ---- SMPL-X (the random-but-valid test model) ---------------------------------------------------


def smplx_motion(model_dir, t: int = 6, seed: int = 0):
    """Random SMPL-X parameters, the model's FK joints ``(T, 22, 3)`` and its rest joints ``(22, 3)``."""
    from graspgen.body.smplx_body import SMPLXBody

    g = torch.Generator().manual_seed(seed)
    p = {
        "global_orient": torch.randn(t, 3, generator=g),
        "body_pose": 0.5 * torch.randn(t, 63, generator=g),
        "transl": torch.tensor([0.4, 1.1, 0.9]) + 0.1 * torch.randn(t, 3, generator=g),
        "betas": torch.randn(10, generator=g),
    }
    model = SMPLXBody(model_dir)
    with torch.no_grad():
        joints = model(p["global_orient"], p["body_pose"], p["transl"], p["betas"].expand(t, -1)).joints
        rest = model(torch.zeros(1, 3), torch.zeros(1, 63), betas=p["betas"][None]).joints[0]
    return p, joints.double().numpy(), rest


@pytest.mark.parametrize("up", ["y", "z"])
def test_smplx_joints_read_back_where_the_model_puts_them(smplx_model_dir, tmp_path, up):
    p, joints, rest = smplx_motion(smplx_model_dir)
    path = tmp_path / "smplx.bvh"
    text = bvh_from_smplx(p["global_orient"], p["body_pose"], p["transl"], rest, FPS, up=up, scale=100.0)
    path.write_text(text)
    assert max_error(read_world(path), joints, up, 100.0) < 1e-4
    # the offsets are the rest joints' differences in the model's (y-up) frame, turned only for up="z"
    offsets = {j.Name: np.array(j.Offset) for j, _, _ in bvhio.readAsBvh(str(path)).Root.layout()}
    knee = rest[JOINT_NAMES.index("left_knee")] - rest[JOINT_NAMES.index("left_hip")]
    turn = np.eye(3) if up == "y" else Y_UP.T
    np.testing.assert_allclose(offsets["left_knee"], 100 * turn @ knee.double().numpy(), atol=1e-4)


def test_smplx_motion_needs_its_rest_joints(smplx_model_dir, body, tmp_path):
    p, joints, rest = smplx_motion(smplx_model_dir, t=4)
    motion = build_motion(body, k=1, t=4, body_model=None)
    motion.body_model, motion.joints = "smplx", torch.from_numpy(joints).float()[None]
    motion.body_params = {n: v[None] for n, v in p.items()}
    with pytest.raises(ValueError, match=r"an SMPL-X motion needs rest_joints=\(22, 3\).*SMPLXBody\(model_dir\)"):
        write_bvh(tmp_path / "m.bvh", motion)
    path = write_bvh(tmp_path / "m.bvh", motion, rest_joints=rest, up="y")
    assert max_error(read_world(path), joints, "y", 1.0) < 1e-4
    with pytest.raises(ValueError, match=r"rest_joints must be \(22, 3\), got \(21, 3\)"):
        bvh_text(motion, rest_joints=rest[:21])


# ---- rotations ---------------------------------------------------------------------------------


def compose(values_deg: np.ndarray, order: str) -> np.ndarray:
    """``(3, 3)`` from channel values (degrees, in channel order), by SpatialTransform (bvhio's own)."""
    by_axis = [0.0, 0.0, 0.0]
    for ch, v in zip(order, values_deg, strict=True):
        by_axis["XYZ".index(ch)] = v
    m = Euler.toMatFrom(glm.radians(glm.vec3(*by_axis)), order=order, extrinsic=False)
    return np.array([[m[c][r] for c in range(3)] for r in range(3)])  # glm is column-major


@pytest.mark.parametrize("order", ["".join(o) for o in itertools.permutations("XYZ")])
def test_euler_channels_compose_back_in_an_independent_library(order):
    g = torch.Generator().manual_seed(1)
    rot = torch.linalg.qr(torch.randn(12, 5, 3, 3, generator=g, dtype=torch.float64))[0]
    rot = (rot * torch.linalg.det(rot)[..., None, None]).numpy()  # proper rotations
    values = euler_channels(rot, order)
    assert values.shape == (12, 5, 3)
    for t, j in itertools.product(range(12), range(5)):
        np.testing.assert_allclose(compose(values[t, j], order), rot[t, j], atol=1e-5)  # glm: float32


def test_euler_channels_stay_continuous_through_gimbal_lock():
    """ZYX with the middle angle sweeping 60° → 120° (exactly 90° in between): no jumps."""
    from graspgen.geometry.rotations import euler_to_matrix

    beta = np.radians(np.linspace(60.0, 120.0, 25))  # 90° is frame 12
    angles = np.stack([np.full(25, 0.2), beta, np.full(25, 0.3)], -1)[:, None]  # (α, β, γ)
    rot = euler_to_matrix(torch.from_numpy(angles)).numpy()
    values = euler_channels(rot, "ZYX")
    for t in range(25):
        np.testing.assert_allclose(compose(values[t, 0], "ZYX"), rot[t, 0], atol=1e-5)
    assert np.abs(np.diff(values[:, 0], axis=0)).max() < 5.0  # 2.5° steps; a branch flip would be 180°


# ---- header and skeleton ------------------------------------------------------------------------


def test_header_joints_channels_frames_and_frame_time(body, tmp_path):
    motion = build_motion(body, k=1, t=7)
    path = write_bvh(tmp_path / "m.bvh", motion, fps=24.0)
    text = path.read_text()
    lines = text.splitlines()
    assert lines[0] == "HIERARCHY" and text.endswith("\n") and all(line.strip() for line in lines)
    names = re.findall(r"^\s*(ROOT|JOINT) (\S+)$", text, flags=re.M)
    assert names[0] == ("ROOT", "pelvis") and [kind for kind, _ in names[1:]] == ["JOINT"] * 21
    assert [n for _, n in names] == [JOINT_NAMES[j] for j in BVH_JOINT_ORDER]
    assert sorted(n for _, n in names) == sorted(JOINT_NAMES)
    channels = re.findall(r"CHANNELS (\d+) (.*)$", text, flags=re.M)
    # y-up's default order keeps the heading (a turn about y) on the last channel
    assert channels[0] == ("6", "Xposition Yposition Zposition Zrotation Xrotation Yrotation")
    assert channels[1:] == [("3", "Zrotation Xrotation Yrotation")] * 21
    z_up = write_bvh(tmp_path / "z.bvh", motion, up="z").read_text()
    assert re.findall(r"CHANNELS 3 (.*)$", z_up, flags=re.M) == ["Zrotation Yrotation Xrotation"] * 21
    assert text.count("End Site") == 5  # head, two feet, two wrists
    assert "Frames: 7" in lines and "Frame Time: 0.04166667" in lines
    frames = lines[lines.index("Frames: 7") + 2 :]
    assert len(frames) == 7 and {len(f.split()) for f in frames} == {6 + 21 * 3}
    assert text.count("{") == text.count("}") == 22 + 5

    bvh = bvhio.readAsBvh(str(path))  # the independent reader agrees
    assert bvh.FrameCount == 7 and bvh.FrameTime == pytest.approx(1 / 24.0, abs=1e-8)
    layout = bvh.Root.layout()
    assert [j.Name for j, _, _ in layout] == [JOINT_NAMES[j] for j in BVH_JOINT_ORDER]
    for joint, _, _ in layout:  # each joint's parent is JOINT_PARENTS'
        for child in joint.Children:
            assert JOINT_NAMES[JOINT_PARENTS[JOINT_NAMES.index(child.Name)]] == joint.Name
    assert "Frame Time: 0.03333333" in bvh_text(motion).splitlines()  # default: the motion's own fps


def test_offsets_are_the_bodys_scaled_rest_offsets(body, tmp_path):
    p = random_params(body, t=2, seed=6)
    path = tmp_path / "cm.bvh"
    path.write_text(bvh_from_procedural(p["angles"], p["transl"], p["betas"], FPS, up="y", scale=100.0))
    rest = fk(body, {**p, "angles": torch.zeros(1, 52, 3, dtype=torch.float64), "transl": torch.zeros(1, 3)})
    rest_joints = rest.all_joints[0].numpy()  # T-pose: every offset is child - parent
    for joint, _, _ in bvhio.readAsBvh(str(path)).Root.layout():
        j = JOINT_NAMES.index(joint.Name)
        expected = np.zeros(3) if j == 0 else Y_UP @ (rest_joints[j] - rest_joints[JOINT_PARENTS[j]]) * 100
        np.testing.assert_allclose(np.array(joint.Offset), expected, atol=1e-4)  # centimetres


def test_end_sites_knuckle_head_top_and_toe_tips(body, tmp_path):
    """Wrists end at the middle-finger knuckle; head and feet at the extremes of their skin."""
    p = random_params(body, t=1, seed=7)
    path = tmp_path / "z.bvh"
    path.write_text(bvh_from_procedural(p["angles"], p["transl"], p["betas"], FPS, up="z"))
    with torch.no_grad():  # the T-pose standing at the origin
        rest = body.forward_angles(torch.zeros(1, 52, 3, dtype=torch.float64), None, p["betas"][None], True)
    joints, skin = rest.all_joints[0].numpy(), rest.vertices[0].numpy()
    sites = {j.Name: np.array(j.EndSite) for j, _, _ in bvhio.readAsBvh(str(path)).Root.layout() if not j.Children}
    assert sorted(sites) == ["head", "left_foot", "left_wrist", "right_foot", "right_wrist"]
    for side in ("left", "right"):
        knuckle = joints[body.joint_index(f"{side}_middle1")] - joints[body.joint_index(f"{side}_wrist")]
        np.testing.assert_allclose(sites[f"{side}_wrist"], knuckle, atol=1e-5)
        toe = joints[JOINT_NAMES.index(f"{side}_foot")] + sites[f"{side}_foot"]
        foot_skin = skin[(skin[:, 2] < 0.1) & ((skin[:, 0] > 0) == (side == "right"))]
        assert abs(toe[1] - foot_skin[:, 1].max()) < 0.005  # the foremost point of that foot
    top = joints[JOINT_NAMES.index("head")] + sites["head"]
    assert abs(top[2] - skin[:, 2].max()) < 0.005  # the top of the head


# ---- bad input ---------------------------------------------------------------------------------


def test_bad_suffix_sample_and_a_motion_without_procedural_parameters(body, tmp_path):
    motion = build_motion(body, k=2, t=3)
    with pytest.raises(ValueError, match=r"m\.txt: a BVH file ends in \.bvh"):
        write_bvh(tmp_path / "m.txt", motion)
    for k in (2, -1):
        with pytest.raises(ValueError, match=rf"sample k={k} out of range: the motion has 2 samples"):
            write_bvh(tmp_path / "m.bvh", motion, k)
    markers_only = build_motion(body, k=1, t=3, body_model=None)
    with pytest.raises(ValueError, match=r"no body \(marker-only\).*graspgen generate --body procedural"):
        bvh_text(markers_only)
    other = build_motion(body, k=1, t=3, body_model="star")
    with pytest.raises(ValueError, match=r"body_model 'star'.*fit-body"):
        write_bvh(tmp_path / "s.bvh", other)
    motion.body_params.pop("betas")
    with pytest.raises(ValueError, match=r"body_params \(body_model 'procedural'\) lack \['betas'\]"):
        bvh_text(motion)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_bad_arrays_and_options_name_what_is_wrong(body):
    p = random_params(body, t=4)
    a, tr, b = p["angles"], p["transl"], p["betas"]
    cases = [
        ((a[:, :22], tr, b), {}, r"angles must be \(T, 52, 3\), got \(4, 22, 3\)"),
        ((a, tr[:3], b), {}, r"transl must be \(4, 3\), got \(3, 3\)"),
        ((a, tr, b[:3]), {}, r"betas must be \(4,\), got \(3,\)"),
        ((a * np.nan, tr, b), {}, r"angles has non-finite values"),
        ((a, tr, b, 0.0), {}, r"fps must be a positive number"),
        ((a, tr, b), {"scale": -1.0}, r"scale must be a positive number"),
        ((a, tr, b), {"up": "x"}, r"up must be 'y' or 'z'"),
        ((a, tr, b), {"rotation_order": "ZZX"}, r"rotation_order must be a permutation of 'XYZ'"),
    ]
    for args, kwargs, message in cases:
        with pytest.raises(ValueError, match=message):
            bvh_from_procedural(*args, **kwargs)
