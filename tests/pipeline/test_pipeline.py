import math
import warnings

import numpy as np
import pytest
import torch
import trimesh

from graspgen import GraspMotion, GraspObject, GraspPipeline
from graspgen.body.procedural import ProceduralBody
from graspgen.body.regressor import MarkerToJoints
from graspgen.pipeline import MotionFileError, MotionInfiller, PlausibilityWarning
from graspgen.pipeline.placement import blend_into, grasp_scores, turn_to_face
from graspgen.stages import (
    GraspPoseOutput,
    StageCheckpointError,
)
from tests.fixtures.stages import tiny_infilling, tiny_liftup, tiny_vae, train_tiny_checkpoints


def averaging_regressor(seed: int = 0) -> MarkerToJoints:
    """A random (22, 143) map whose rows sum to 1, like a fitted regressor."""
    w = torch.rand(22, 143, generator=torch.Generator().manual_seed(seed))
    return MarkerToJoints(w / w.sum(1, keepdim=True))


def mug(position=(1.0, 0.5, 0.8)) -> GraspObject:
    return GraspObject.from_mesh(trimesh.creation.cylinder(radius=0.04, height=0.1), seed=1, position=position)


@pytest.fixture(scope="module")
def pipeline() -> GraspPipeline:
    # An untrained VAE's coarse body is only 1-2 cm wide, so the body frame its refiner works in
    # amplifies the float round-off of a moved scene 10-100x (a trained body is ~50x wider); the
    # equivariance tests below hold at 1e-5 for this initialisation, not for every one.
    torch.manual_seed(1)
    infill = tiny_infilling(zero_init_head=False)  # not the plain interpolation
    return GraspPipeline(tiny_vae(), infill, tiny_liftup(), averaging_regressor()).eval()


# ---- a consistent little world: a rigid body whose markers are linear in its joints -------------


def _standing_body():
    body = ProceduralBody()
    out = body.forward_angles(body.neutral_angles(1))
    joints, markers = out.joints[0], out.markers[0]
    shift = joints[0] * torch.tensor([1.0, 1.0, 0.0])
    return joints - shift, markers - shift


class LinearLifter(torch.nn.Module):
    """markers = A · joints with A (143, 22) rows summing to one (commutes with rigid motions)."""

    def __init__(self, a: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer("a", a)

    def lift(self, joints):
        return torch.einsum("nj,...jc->...nc", self.a, joints)


class TemplateSampler(torch.nn.Module):
    """Samples the standing body 0.45 m in front of the object (approach frame: the body at −y),
    turned by a random yaw of up to ±yaw_deg about the object and with 5 mm marker noise."""

    grasp_frame = "approach"

    def __init__(self, markers: torch.Tensor, yaw_deg: float = 20.0, contact: torch.Tensor | None = None) -> None:
        super().__init__()
        self.register_buffer("template", markers + torch.tensor([0.0, -0.45, 0.0]))
        self.register_buffer("contact", torch.zeros(len(markers)) if contact is None else contact)
        self.yaw_deg = yaw_deg

    def sample(self, object_points, object_normals, object_height, num_samples=1, generator=None):
        b, p = object_points.shape[:2]
        yaw = (torch.rand(b, num_samples, generator=generator) * 2 - 1) * math.radians(self.yaw_deg)
        c, s = yaw.cos(), yaw.sin()
        rot = torch.zeros(b, num_samples, 3, 3)
        rot[..., 0, 0], rot[..., 0, 1], rot[..., 1, 0], rot[..., 1, 1], rot[..., 2, 2] = c, -s, s, c, 1.0
        noise = torch.randn(b, num_samples, *self.template.shape, generator=generator) * 0.005
        markers = self.template @ rot.transpose(-1, -2) + noise
        contact = self.contact.expand(b, num_samples, -1)
        return GraspPoseOutput(markers, contact, torch.zeros(b, num_samples, p))


@pytest.fixture(scope="module")
def rigid_world() -> GraspPipeline:
    joints, markers = _standing_body()
    a = torch.exp(-torch.cdist(markers, joints).pow(2) / 0.01)
    a = a / a.sum(1, keepdim=True)
    w = torch.linalg.pinv(a.double()).float()  # W·A = I, rows sum to one
    infill = tiny_infilling()  # zero-initialised: the linear interpolation
    return GraspPipeline(
        TemplateSampler(a @ joints), infill, LinearLifter(a), MarkerToJoints(w), standing_body=(joints, a @ joints)
    ).eval()


class ProceduralLifter(torch.nn.Module):
    """Markers of the procedural body posed onto the joints (an exact LiftUp for that body)."""

    def __init__(self) -> None:
        super().__init__()
        self.body = ProceduralBody()

    def lift(self, joints):
        from graspgen.fitting import fit_betas, solve_pose

        flat = joints.reshape(-1, 22, 3)
        betas = fit_betas(flat[:1], self.body).expand(len(flat), -1)
        return solve_pose(self.body, betas, flat).forward(self.body).markers.reshape(*joints.shape[:-2], 143, 3)


def _soft_body(reach: bool):
    """The procedural body standing with soft knees (as people and the synthetic data stand: a
    locked-straight leg is the leg IK's singular point), its right arm reaching forward when
    ``reach``; canonical ``(joints, markers)``."""
    body = ProceduralBody()
    angles = body.neutral_angles(1)
    if reach:
        angles[:, body.joint_index("right_shoulder")] = torch.tensor([0.0, 0.5, 1.2])
        angles[:, body.joint_index("right_elbow")] = torch.tensor([0.0, 0.0, 0.4])
    for side in ("left", "right"):
        angles[:, body.joint_index(f"{side}_hip"), 0] = 0.1
        angles[:, body.joint_index(f"{side}_knee"), 0] = -0.2
        angles[:, body.joint_index(f"{side}_ankle"), 0] = 0.1
    out = body.forward_angles(angles, torch.tensor([[0.0, 0.0, -0.01]]))
    shift = out.joints[0, 0] * torch.tensor([1.0, 1.0, 0.0])
    return out.joints[0] - shift, out.markers[0] - shift


def _procedural_regressor(seed: int = 0) -> MarkerToJoints:
    """The marker → joint map fitted (rows summing to 1) on random poses of the procedural body."""
    from graspgen.body.regressor import solve_joint_regressor

    body = ProceduralBody()
    g = torch.Generator().manual_seed(seed)
    angles = body.neutral_angles(300) + (torch.rand(300, 52, 3, generator=g) - 0.5) * 0.6
    angles = body.clamp_angles(angles)
    out = body.forward_angles(angles, None, torch.randn(300, 4, generator=g))
    a = out.markers.double().permute(0, 2, 1).reshape(-1, 143).numpy()  # (R·3, N)
    b = out.joints.double().permute(0, 2, 1).reshape(-1, 22).numpy()
    return MarkerToJoints(solve_joint_regressor(a.T @ a, a.T @ b))


@pytest.fixture(scope="module")
def procedural_world() -> GraspPipeline:
    """A world where every part is the procedural body's: grasps of a reaching body placed in
    front of the object, a regressor and a lifter of that body, the linear interpolation."""
    _, markers = _soft_body(reach=True)
    contact = torch.zeros(143)
    contact[ProceduralBody().marker_set.groups["right_palm"]] = 0.9  # the palm is predicted to touch
    return GraspPipeline(
        TemplateSampler(markers, contact=contact), tiny_infilling(), ProceduralLifter(), _procedural_regressor(),
        standing_body=_soft_body(reach=False),
    ).eval()  # fmt: skip


# ---- generation -------------------------------------------------------------------------------


def test_the_default_body_path_is_one_person_with_planted_feet_and_the_hand_on_the_object(procedural_world, tmp_path):
    from graspgen.metrics import functional as MF
    from graspgen.metrics.plausibility import bone_lengths

    obj = mug(position=(0.0, 0.0, 0.9))
    _, start_markers = procedural_world.standing_start(obj, 1.2, 30.0)
    motion = procedural_world.generate(obj, start_markers, num_samples=2, generator=torch.Generator().manual_seed(0))
    assert motion.body_model == "procedural" and motion.metadata["settings"]["body"] == "procedural"
    assert motion.body_params["angles"].shape == (2, 61, 52, 3) and motion.body_params["betas"].shape == (2, 4)
    lengths = bone_lengths(motion.joints)
    assert (lengths - lengths[:, :1]).abs().max() < 1e-4  # one body from start to grasp
    assert torch.equal(motion.body_params["betas"][0], motion.body_params["betas"][1])  # the start pose's person
    # the motion ends exactly in its (refined) grasp and starts in the body fitted to the start pose
    torch.testing.assert_close(motion.markers[:, -1], motion.grasp_markers, rtol=0, atol=1e-5)
    torch.testing.assert_close(motion.joints[:, -1], motion.grasp_joints, rtol=0, atol=1e-5)
    assert (motion.markers[:, 0] - start_markers).norm(dim=-1).max() < 0.01
    heels = motion.markers[:, :, procedural_world.procedural.marker_set.heels]
    assert MF.foot_skating(heels) < 0.2 and MF.heel_contact(heels) == 1.0
    steps = motion.metadata["steps"]
    assert len(steps) == 2 and all(len(s["swings"]) >= 2 for s in steps)
    assert MF.foot_steps(heels).tolist() == [len(s["swings"]) for s in steps]
    for report in motion.metadata["plausibility"]:
        assert report["final_hand_distance"] < 0.01 and report["hand_depth"] < 0.005
        assert not {"bone_lengths", "shoulder_width", "foot_skating", "hand_inside_object"} & set(report["failed"])
    # the body's parameters give back its markers (and the surface built from them is that body's)
    p = motion.body_params
    again = procedural_world.procedural.forward_angles(
        p["angles"].flatten(0, 1), p["transl"].flatten(0, 1), p["betas"].repeat_interleave(61, 0)
    )
    torch.testing.assert_close(again.markers.reshape(motion.markers.shape), motion.markers, rtol=0, atol=1e-4)
    # the file keeps the body's parameters; its surface is rebuilt from them
    back = GraspMotion.load(motion.save(tmp_path / "m.npz"))
    assert back.body_model == "procedural" and back.body_vertices is None
    surface = back.sample(1)
    assert (
        surface["body_vertices"].shape[0] == 61 and int(surface["body_faces"].max()) < surface["body_vertices"].shape[1]
    )


def test_the_body_path_is_reproducible_and_moves_with_the_scene(procedural_world):
    obj = mug(position=(0.0, 0.0, 0.9))
    start, _ = procedural_world.standing_start(obj, 1.0, 200.0)
    kw = dict(num_samples=2, warn=False)
    a = procedural_world.generate(obj, start, generator=torch.Generator().manual_seed(5), **kw)
    b = procedural_world.generate(obj, start, generator=torch.Generator().manual_seed(5), **kw)
    torch.testing.assert_close(a.markers, b.markers, rtol=0, atol=0)
    assert a.metadata["steps"] == b.metadata["steps"]
    # without the ranking (whose choice between near-equal grasps float round-off may flip) the
    # refinement, steps and body move with the scene — the body to 2 cm, the right hand to 5 cm:
    # the refinement's Adam steps amplify the round-off of the moved scene, most in the hands and
    # arms, whose nearest surface points change from one step to the next
    kw["oversample"] = 1
    a = procedural_world.generate(obj, start, generator=torch.Generator().manual_seed(5), **kw)
    shift = torch.tensor([0.7, -0.3, 0.0])
    c = procedural_world.generate(
        mug(position=(0.7, -0.3, 0.9)), start + shift, generator=torch.Generator().manual_seed(5), **kw
    )
    assert c.metadata["steps"] == a.metadata["steps"]
    hand = procedural_world.procedural.marker_set.right_hand
    body = torch.ones(143, dtype=torch.bool)
    body[hand] = False
    torch.testing.assert_close(c.markers[:, :, body], a.markers[:, :, body] + shift, rtol=0, atol=2e-2)
    torch.testing.assert_close(c.markers[:, :, hand], a.markers[:, :, hand] + shift, rtol=0, atol=5e-2)
    torch.testing.assert_close(c.joints[:, :20], a.joints[:, :20] + shift, rtol=0, atol=1e-2)


def test_generate_shapes_endpoints_and_metadata_on_the_marker_path(pipeline):
    obj = mug()
    start, _ = pipeline.standing_start(obj, 1.0, -90.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)  # untrained stages: nothing is plausible
        motion = pipeline.generate(
            obj, start, num_samples=3, generator=torch.Generator().manual_seed(0), body="markers"
        )
    assert isinstance(motion, GraspMotion)
    assert motion.markers.shape == (3, 61, 143, 3) and motion.joints.shape == (3, 61, 22, 3)
    assert motion.grasp_markers.shape == (3, 143, 3) and motion.grasp_joints.shape == (3, 22, 3)
    assert motion.marker_contact.shape == (3, 143) and motion.object_contact.shape == (3, 2048)
    assert ((motion.object_contact >= 0) & (motion.object_contact <= 1)).all()
    # first frame = the start pose; last frame = the generated grasp, exactly
    torch.testing.assert_close(motion.joints[:, 0], start.expand(3, -1, -1), rtol=0, atol=0)
    torch.testing.assert_close(motion.joints[:, -1], pipeline.marker_to_joints(motion.grasp_markers), rtol=0, atol=0)
    torch.testing.assert_close(motion.markers[:, -1], motion.grasp_markers, rtol=0, atol=0)
    # before the blend the markers are LiftUp's
    lifted = pipeline.liftup.lift(motion.joints)
    torch.testing.assert_close(motion.markers[:, : -pipeline.blend_frames], lifted[:, : -pipeline.blend_frames])
    meta = motion.metadata
    assert len(meta["scores"]) == 3 and len(meta["plausibility"]) == 3
    assert meta["settings"]["placement"] == "facing" and meta["settings"]["oversample"] == 4
    assert {"bone_length_error", "foot_height_end", "final_hand_distance", "failed"} <= set(meta["plausibility"][0])
    assert [s["score"] for s in meta["scores"]] == sorted(s["score"] for s in meta["scores"])


def test_same_seed_same_motions_and_moving_the_scene_moves_the_motion(pipeline):
    obj = mug()
    start, _ = pipeline.standing_start(obj, 1.2, 200.0)
    kw = dict(num_samples=2, warn=False, body="markers")
    a = pipeline.generate(obj, start, generator=torch.Generator().manual_seed(5), **kw)
    b = pipeline.generate(obj, start, generator=torch.Generator().manual_seed(5), **kw)
    torch.testing.assert_close(a.markers, b.markers, rtol=0, atol=0)
    # moving object and start pose together on the floor moves everything along
    shift = torch.tensor([0.7, -0.3, 0.0])
    c = pipeline.generate(
        mug(position=(1.7, 0.2, 0.8)), start + shift, generator=torch.Generator().manual_seed(5), **kw
    )
    torch.testing.assert_close(c.grasp_markers, a.grasp_markers + shift, rtol=0, atol=2e-5)
    torch.testing.assert_close(c.joints, a.joints + shift, rtol=0, atol=2e-5)


@pytest.mark.parametrize("angle", [0.0, 90.0, 180.0, 270.0])
def test_placement_faces_the_start(pipeline, angle):
    """The grasp body stands on the side of the object that faces the start pose, wherever it is."""
    obj = mug()
    start, _ = pipeline.standing_start(obj, 1.0, angle)
    motion = pipeline.generate(
        obj, start, num_samples=4, generator=torch.Generator().manual_seed(1), warn=False, body="markers"
    )
    centre = obj.centroid[:2]
    to_grasp = motion.grasp_joints[:, 0, :2] - centre
    to_start = start[0, :2] - centre
    cos = torch.nn.functional.cosine_similarity(to_grasp, to_start.expand_as(to_grasp), dim=-1)
    assert (cos > 1 - 1e-4).all()
    # "sampled" keeps the sampler's yaw: the untrained VAE puts its bodies anywhere
    sampled = pipeline.generate(
        obj, start, num_samples=4, placement="sampled", generator=torch.Generator().manual_seed(1), warn=False,
        body="markers",
    )  # fmt: skip
    to_grasp = sampled.grasp_joints[:, 0, :2] - centre
    assert (torch.nn.functional.cosine_similarity(to_grasp, to_start.expand_as(to_grasp), dim=-1) < 1 - 1e-3).any()


def test_turn_to_face_rotates_about_the_object_axis():
    g = torch.Generator().manual_seed(0)
    markers = torch.randn(5, 143, 3, generator=g)
    pelvis = markers[:, 0]
    centre = torch.tensor([0.3, -0.2, 0.9])
    target = torch.randn(5, 3, generator=g) * 2
    turned, yaw = turn_to_face(markers, pelvis, centre, target)
    # heights and horizontal distances to the axis are kept
    torch.testing.assert_close(turned[..., 2], markers[..., 2])
    torch.testing.assert_close(
        (turned[..., :2] - centre[:2]).norm(dim=-1), (markers[..., :2] - centre[:2]).norm(dim=-1), atol=1e-5, rtol=0
    )
    d = torch.nn.functional.cosine_similarity(turned[:, 0, :2] - centre[:2], target[:, :2] - centre[:2], dim=-1)
    torch.testing.assert_close(d, torch.ones(5), atol=1e-5, rtol=0)
    assert (yaw.abs() <= math.pi + 1e-6).all()


def test_ranking_keeps_the_best_of_the_drawn_grasps(pipeline):
    """K = 1 from 4 drawn is the best-scoring of the 4 grasps that K = 4, oversample = 1 draws
    (same latents for the same seed)."""
    obj = mug()
    start, _ = pipeline.standing_start(obj, 1.0, 45.0)
    all4 = pipeline.generate(
        obj, start, num_samples=4, oversample=1, generator=torch.Generator().manual_seed(3), warn=False
    )
    best = pipeline.generate(
        obj, start, num_samples=1, oversample=4, generator=torch.Generator().manual_seed(3), warn=False
    )
    ref = pipeline._reference(start[None], None)
    scores = grasp_scores(all4.grasp_markers, all4.grasp_joints, obj.points, obj.normals, ref)["score"]
    torch.testing.assert_close(best.grasp_markers[0], all4.grasp_markers[int(scores.argmin())])
    assert best.metadata["scores"][0]["rank_of"] == 4


def test_motion_ends_in_the_grasp_without_a_velocity_spike(rigid_world):
    obj = mug(position=(0.0, 0.0, 0.8))
    start, start_markers = rigid_world.standing_start(obj, 1.3, 120.0)
    motion = rigid_world.generate(
        obj, start_markers, num_samples=4, generator=torch.Generator().manual_seed(0), warn=False, body="markers"
    )
    torch.testing.assert_close(motion.markers[:, -1], motion.grasp_markers, rtol=0, atol=0)
    torch.testing.assert_close(
        motion.markers[:, 0], start_markers.expand(4, -1, -1), rtol=0, atol=0
    )  # given as markers
    speed = (motion.markers[:, 1:] - motion.markers[:, :-1]).norm(dim=-1).amax(dim=-1)  # (K, T-1) fastest marker
    tail, rest = speed[:, -10:].amax(dim=1), speed[:, 10:-10].amax(dim=1)
    assert (tail <= 1.25 * rest).all(), (tail, rest)
    # ... where a hard switch from LiftUp's last frame to the grasp would jump by the residual
    lifted = rigid_world.liftup.lift(motion.joints)
    hard = torch.cat([lifted[:, :-1], motion.grasp_markers[:, None]], dim=1)
    hard_tail = (hard[:, 1:] - hard[:, :-1]).norm(dim=-1).amax(dim=-1)[:, -10:].amax(dim=1)
    assert (hard_tail > 1.5 * rest).all(), (hard_tail, rest)


def test_blend_into_is_exact_smooth_and_local():
    g = torch.Generator().manual_seed(0)
    markers = torch.cumsum(torch.randn(2, 30, 5, 3, generator=g) * 0.01, dim=1)
    target = markers[:, -1] + 0.1
    out = blend_into(markers, target, frames=10)
    torch.testing.assert_close(out[:, -1], target, rtol=0, atol=0)
    torch.testing.assert_close(out[:, :19], markers[:, :19])  # untouched before the blend window
    extra = (out - markers)[:, :, 0, 0]  # the added offset: monotone from 0 to 0.1
    assert (extra[:, 1:] - extra[:, :-1] >= -1e-7).all()
    start = blend_into(markers, markers[:, 0] - 0.1, frames=5, at="start")
    torch.testing.assert_close(start[:, 0], markers[:, 0] - 0.1, rtol=0, atol=0)
    torch.testing.assert_close(start[:, 6:], markers[:, 6:])


# ---- inputs ---------------------------------------------------------------------------------


def test_inputs_in_every_accepted_form(pipeline, tmp_path):
    mesh = trimesh.creation.box(extents=(0.1, 0.06, 0.12))
    mesh.apply_translation((0.0, 0.0, 0.86))
    path = tmp_path / "box.ply"
    mesh.export(path)
    obj = GraspObject.from_mesh(path, seed=0)
    assert obj.name == "box" and obj.vertices.shape == (8, 3) and obj.faces.shape == (12, 3)
    start, start_markers = pipeline.standing_start(obj, 1.0, 0.0)
    g = lambda: torch.Generator().manual_seed(2)  # noqa: E731
    kw = dict(num_samples=2, warn=False, body="markers")
    ref = pipeline.generate(path, start, generator=g(), **kw)
    # trimesh, points + normals (numpy, batched), joints with a leading batch, numpy joints
    same = [
        pipeline.generate(mesh, start, generator=g(), **kw),
        pipeline.generate((obj.points.numpy()[None], obj.normals.numpy()[None]), start[None], generator=g(), **kw),
        pipeline.generate(obj.points.numpy(), start.numpy(), object_normals=obj.normals, generator=g(), **kw),
    ]
    for m in same:
        torch.testing.assert_close(m.grasp_markers, ref.grasp_markers)
        torch.testing.assert_close(m.joints, ref.joints)
    # a mesh at the origin with an object pose = the mesh moved there
    origin = mesh.copy()
    origin.apply_translation((-0.3, 0.0, -0.86))
    pose = np.eye(4)
    pose[:3, 3] = (0.3, 0.0, 0.86)
    posed = pipeline.generate(origin, start, object_pose=pose, generator=g(), **kw)
    torch.testing.assert_close(posed.grasp_markers, ref.grasp_markers, atol=1e-5, rtol=0)
    # markers as the start pose go through the regressor; one start per motion
    by_markers = pipeline.generate(obj, start_markers, generator=g(), **kw)
    torch.testing.assert_close(by_markers.joints[:, 0], pipeline.marker_to_joints(start_markers).expand(2, -1, -1))
    two = torch.stack([start, start + torch.tensor([0.2, 0.0, 0.0])])
    per_motion = pipeline.generate(obj, two, generator=g(), **kw)
    torch.testing.assert_close(per_motion.joints[:, 0], two, rtol=0, atol=0)
    assert per_motion.start_joints.shape == (2, 22, 3)


def test_bad_inputs_raise_clear_errors(pipeline, tmp_path):
    obj = mug()
    start, _ = pipeline.standing_start(obj)
    empty = tmp_path / "empty.ply"
    empty.write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n"
        "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
    )
    with pytest.raises(ValueError, match="empty mesh|no faces"):
        pipeline.generate(empty, start)
    with pytest.raises(FileNotFoundError, match="no such file"):
        pipeline.generate(tmp_path / "missing.obj", start)
    bad = start.clone()
    bad[3, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        pipeline.generate(obj, bad)
    with pytest.raises(ValueError, match=r"joints \(22, 3\) or markers \(143, 3\).*\(140, 3\)"):
        pipeline.generate(obj, torch.zeros(140, 3))
    with pytest.raises(ValueError, match="one per motion"):
        pipeline.generate(obj, start.expand(3, -1, -1), num_samples=2)
    with pytest.raises(ValueError, match="placement"):
        pipeline.generate(obj, start, placement="random")
    with pytest.raises(ValueError, match="object_normals"):
        pipeline.generate(obj.points, start)
    with pytest.raises(ValueError, match="below the floor"):
        pipeline.generate(mug(position=(1.0, 0.5, -0.3)), start)
    # a 3-point cloud (once a silent motion with the hand 6.5 cm off), a mesh with NaN vertices
    with pytest.raises(ValueError, match=r"3 surface points, shape \(3, 3\); at least 512"):
        pipeline.generate((obj.points[:3], obj.normals[:3]), start)
    broken = trimesh.creation.box(extents=(0.1, 0.06, 0.12))
    broken.vertices[[1, 6]] = np.nan
    broken.export(tmp_path / "broken.obj")
    with pytest.raises(ValueError, match=r"broken\.obj: 2 of 8 vertices are NaN or inf \(indices 1, 6\)"):
        pipeline.generate(tmp_path / "broken.obj", start)


def test_unusual_scenes_warn_and_unreachable_ones_are_refused(pipeline):
    from graspgen.pipeline.scene import ObjectHeightError

    obj = mug()
    high = mug(position=(1.0, 0.5, 2.6))
    near, _ = pipeline.standing_start(high, 1.0, 0.0)
    with pytest.raises(ObjectHeightError, match="outside the supported"):
        pipeline.generate(high, near, num_samples=1)
    floating, _ = pipeline.standing_start(obj, 1.0, 0.0)
    with pytest.warns(PlausibilityWarning, match="not standing on the floor"):
        pipeline.generate(obj, floating + torch.tensor([0.0, 0.0, 0.5]), num_samples=1)


def test_the_height_refusal_quotes_the_range_it_checks(pipeline):
    from graspgen.pipeline.scene import ObjectHeightError

    base = mug(position=(1.0, 0.5, 0.0))
    joints, _ = pipeline.standing_start(base, 1.0, 0.0)
    reference = pipeline._reference(joints[None], None)
    low, high = reference.object_height_range  # a start pose's reference: the default 0.30–1.60 m
    for centroid, refused in ((high + 0.14, False), (high + 0.16, True), (low - 0.14, False), (low - 0.16, True)):
        obj = mug(position=(1.0, 0.5, centroid - float(base.centroid[2])))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PlausibilityWarning)
            if refused:
                with pytest.raises(ObjectHeightError) as err:
                    pipeline._check_scene(obj, joints[None], reference)
                assert f"{low - 0.15:.3f}–{high + 0.15:.3f} m" in str(err.value), str(err.value)
            else:
                pipeline._check_scene(obj, joints[None], reference)


# ---- files ----------------------------------------------------------------------------------


def test_motion_file_round_trip_and_pickles_refused(pipeline, tmp_path):
    obj = mug()
    start, _ = pipeline.standing_start(obj)
    motion = pipeline.generate(obj, start, num_samples=2, generator=torch.Generator().manual_seed(0), warn=False)
    path = motion.save(tmp_path / "motion.npz")
    with np.load(path, allow_pickle=False) as f:
        assert str(f["format"]) == "graspgen-motion/1"
        assert {"markers", "joints", "grasp_markers", "grasp_joints", "marker_contact", "object_contact",
                "object_points", "object_vertices", "object_faces", "start_joints", "fps",
                "metadata"} <= set(f.files)  # fmt: skip
    back = GraspMotion.load(path)
    for key in (
        "markers",
        "joints",
        "grasp_markers",
        "grasp_joints",
        "marker_contact",
        "object_contact",
        "object_points",
        "start_joints",
        "object_vertices",
    ):
        torch.testing.assert_close(getattr(back, key), getattr(motion, key).float())
    assert torch.equal(back.object_faces, motion.object_faces)
    assert back.metadata["plausibility"] == motion.metadata["plausibility"] and back.fps == 30.0
    assert not list(tmp_path.glob(".motion*"))  # atomic: no temp file left
    # an .npz holding a pickled object is refused, never unpickled
    np.savez(tmp_path / "evil.npz", markers=np.array([{"a": 1}], dtype=object), format=np.asarray("graspgen-motion/1"))
    with pytest.raises(MotionFileError, match="pickled"):
        GraspMotion.load(tmp_path / "evil.npz")
    (tmp_path / "picture.npz").write_bytes(b"\x89PNG\r\n")
    with pytest.raises(MotionFileError, match="not an .npz"):
        GraspMotion.load(tmp_path / "picture.npz")
    np.savez(tmp_path / "other.npz", format=np.asarray("something/2"))
    with pytest.raises(MotionFileError, match="'format'"):
        GraspMotion.load(tmp_path / "other.npz")


def test_bundle_round_trip_and_wrong_stage_checkpoints(synthetic_cache_dir, tmp_path):
    paths = train_tiny_checkpoints(synthetic_cache_dir, tmp_path / "ckpt", steps=1)
    np.save(tmp_path / "regressor.npy", averaging_regressor().weights.numpy())
    pipe = GraspPipeline.from_checkpoints(paths["pose"], paths["infill"], paths["liftup"], tmp_path / "regressor.npy")
    assert not pipe.training
    bundle = pipe.save(tmp_path / "bundle", training_data={"cache": synthetic_cache_dir})
    assert {p.name for p in bundle.iterdir()} == {
        "grasp_pose.ckpt",
        "infilling.ckpt",
        "liftup.ckpt",
        "joint_regressor.npy",
        "manifest.json",
    }
    back = GraspPipeline.load(bundle)
    obj = mug()
    start, _ = pipe.standing_start(obj)
    a = pipe.generate(obj, start, num_samples=2, generator=torch.Generator().manual_seed(0), warn=False)
    b = back.generate(obj, start, num_samples=2, generator=torch.Generator().manual_seed(0), warn=False)
    torch.testing.assert_close(a.markers, b.markers, rtol=0, atol=0)
    assert b.metadata["bundle"] == str(bundle) and b.metadata["training_data"] == {"cache": synthetic_cache_dir}
    with pytest.raises(StageCheckpointError, match="TemporalInfilling"):
        GraspPipeline.from_checkpoints(paths["pose"], paths["liftup"], paths["liftup"], tmp_path / "regressor.npy")
    with pytest.raises(StageCheckpointError, match="a LiftUp checkpoint, expected GraspPoseVAE"):
        GraspPipeline.from_checkpoints(
            bundle / "liftup.ckpt", paths["infill"], paths["liftup"], tmp_path / "regressor.npy"
        )
    with pytest.raises(FileNotFoundError, match="TemporalInfilling checkpoint not found"):
        GraspPipeline.from_checkpoints(
            paths["pose"], tmp_path / "missing.ckpt", paths["liftup"], tmp_path / "regressor.npy"
        )
    (bundle / "joint_regressor.npy").unlink()
    with pytest.raises(FileNotFoundError, match="missing joint_regressor.npy"):
        GraspPipeline.load(bundle)


class MinimumJerk:  # a plain object: the roles are protocols, not base classes
    def infill(self, start_joints, end_joints):
        tau = torch.linspace(0, 1, 61)
        s = (10 * tau**3 - 15 * tau**4 + 6 * tau**5)[None, :, None, None]
        return start_joints[:, None] + s * (end_joints - start_joints)[:, None]


def test_swapping_a_stage_changes_only_that_stage(pipeline):
    obj = mug()
    start, _ = pipeline.standing_start(obj)
    g = lambda: torch.Generator().manual_seed(4)  # noqa: E731
    # no table: its arm lift (hand_over_support) would change the infilled joints
    learned = pipeline.generate(obj, start, num_samples=2, generator=g(), warn=False, body="markers", support=None)
    swapped = GraspPipeline(pipeline.pose, pipeline.infill, pipeline.liftup, pipeline.marker_to_joints).eval()
    swapped.infill = MinimumJerk()
    assert "infill" not in dict(swapped.named_children()) and isinstance(swapped.infill, MotionInfiller)
    other = swapped.generate(obj, start, num_samples=2, generator=g(), warn=False, body="markers", support=None)
    torch.testing.assert_close(other.grasp_markers, learned.grasp_markers, rtol=0, atol=0)  # same grasps
    torch.testing.assert_close(other.joints[:, [0, -1]], learned.joints[:, [0, -1]], rtol=0, atol=0)  # same ends
    assert not torch.allclose(other.joints[:, 1:-1], learned.joints[:, 1:-1])
    torch.testing.assert_close(other.joints, MinimumJerk().infill(start.expand(2, -1, -1), other.grasp_joints))


def test_generate_fits_an_smplx_body_and_keeps_it_in_the_file(rigid_world, smplx_model_dir, tmp_path):
    obj = mug(position=(0.0, 0.0, 0.8))
    _, start_markers = rigid_world.standing_start(obj, 1.0, 0.0)
    with pytest.raises(ValueError, match="body must be"):
        rigid_world.generate(obj, start_markers, num_samples=1, body="mesh")
    motion = rigid_world.generate(obj, start_markers, num_samples=1, generator=torch.Generator().manual_seed(0),
                                  warn=False, body="smplx", model_dir=smplx_model_dir)  # fmt: skip
    assert (
        motion.body_model == "smplx" and motion.body_vertices.shape[:2] == (1, 61) and motion.body_faces.shape[1] == 3
    )
    assert motion.body_params["body_pose"].shape == (1, 61, 63) and motion.body_params["betas"].shape == (1, 10)
    back = GraspMotion.load(motion.save(tmp_path / "m.npz"))
    torch.testing.assert_close(back.body_vertices, motion.body_vertices)
    torch.testing.assert_close(back.body_params["transl"], motion.body_params["transl"])
    assert obj.grid_sdf() is obj.grid_sdf()  # built once per object


def test_start_pose_as_smplx_parameters(pipeline, smplx_model_dir):
    from graspgen.body import SMPLXBody

    body = SMPLXBody(smplx_model_dir)
    params = {
        "global_orient": np.zeros(3, np.float32),
        "body_pose": np.zeros(63, np.float32),
        "transl": np.array([1.0, -0.5, 0.0], np.float32),
    }
    with pytest.raises(ValueError, match="body_model="):
        pipeline.generate(mug(), params, num_samples=1)
    motion = pipeline.generate(
        mug(), params, num_samples=1, body_model=body, generator=torch.Generator().manual_seed(0), warn=False,
        body="markers",
    )  # fmt: skip
    expected = body(**{k: torch.from_numpy(v)[None] for k, v in params.items()})
    torch.testing.assert_close(motion.joints[0, 0], expected.joints[0])
    torch.testing.assert_close(motion.markers[0, 0], expected.markers[0])  # the start markers are blended in
