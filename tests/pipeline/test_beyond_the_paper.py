"""Beyond the paper's setting, with the shipped model: the table the object stands on, either
hand, any distance (docs/pipeline.md)."""

import math
import warnings

import pytest
import torch

from graspgen import GraspPipeline
from graspgen.body.markers import load_marker_set
from graspgen.geometry.support import BoxSupport
from graspgen.metrics.plausibility import bone_lengths, hand_object_distance
from graspgen.pipeline.mirror import SagittalMirror, mirror_motion, mirror_object, mirror_start, mirror_support
from graspgen.pipeline.objects import GraspObject
from graspgen.pipeline.pipeline import PlausibilityWarning, choose_hand

MS = load_marker_set()


@pytest.fixture(scope="module")
def pipe() -> GraspPipeline:
    return GraspPipeline.default()


@pytest.fixture(scope="module")
def can() -> GraspObject:
    import trimesh

    return GraspObject.from_mesh(trimesh.creation.cylinder(radius=0.035, height=0.12), seed=0, position=(0, 0, 0.8))


TABLE = BoxSupport((0.0, 0.0), size=(1.2, 0.6), height=0.8)  # the can at its centre


def _generate(pipe, obj, start, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PlausibilityWarning)
        return pipe.generate(obj, start, generator=torch.Generator().manual_seed(3), **kw)


def _symmetric_start(pipe, obj):
    """A start standing at x = 0 facing +y whose left and right sides mirror each other exactly,
    so that its sagittal plane is x = 0 and reflecting through it is exact in floating point."""
    from graspgen.body.symmetry import joint_mirror_permutation

    joints, _ = pipe.standing_start(obj, 1.0, 270.0)
    joints = joints - joints[0] * torch.tensor([1.0, 0.0, 0.0])
    flipped = joints[joint_mirror_permutation()] * torch.tensor([-1.0, 1.0, 1.0])
    return (joints + flipped) / 2


def test_the_mirrored_scene_gives_the_mirrored_motion(pipe):
    import trimesh

    # the can off the plane, on a table that is not centred on it either
    can = GraspObject.from_mesh(trimesh.creation.cylinder(radius=0.035, height=0.12), seed=0, position=(0.2, 1.0, 0.8))
    table = BoxSupport((0.1, 1.2), size=(1.2, 0.6), height=0.8)
    start = _symmetric_start(pipe, GraspObject.from_mesh(trimesh.creation.box((0.1, 0.1, 0.1)), position=(0, 1, 0.8)))
    m = SagittalMirror.from_start(start)
    assert torch.equal(m.points(can.points), can.points * torch.tensor([-1.0, 1.0, 1.0]))  # exact reflection
    right = _generate(pipe, can, start, num_samples=2, support=table, hand="right")
    m_start, _ = mirror_start(start[None], None, m)
    left = _generate(
        pipe, mirror_object(can, m), m_start[0], num_samples=2, support=mirror_support(table, m), hand="left"
    )
    expected = mirror_motion(right, m)
    for key in ("markers", "joints", "grasp_markers", "grasp_joints", "marker_contact"):
        torch.testing.assert_close(getattr(left, key), getattr(expected, key), rtol=0, atol=1e-5, msg=key)
    for key in ("angles", "transl", "betas"):
        torch.testing.assert_close(left.body_params[key], expected.body_params[key], rtol=0, atol=1e-5, msg=key)
    assert left.metadata["hand"] == "left" and right.metadata["hand"] == "right"
    for a, b in zip(left.metadata["steps"], right.metadata["steps"], strict=True):
        assert [s["foot"] for s in a["swings"]] == [{"left": "right", "right": "left"}[s["foot"]] for s in b["swings"]]
    # left and right really differ: the left hand holds the mirrored can
    assert float((left.markers - right.markers).abs().max()) > 0.1


def test_a_left_hand_grasp_touches_with_the_left_hand(pipe, can):
    _, markers = pipe.standing_start(can, 1.0, 0.0)
    motion = _generate(pipe, can, markers, num_samples=2, support=TABLE, hand="left")
    left = hand_object_distance(motion.markers[:, -1], can.points, can.normals, hand="left")
    right = hand_object_distance(motion.markers[:, -1], can.points, can.normals, hand="right")
    assert float(left.max()) <= 0.01 and float(right.min()) > 0.05
    assert motion.metadata["hand"] == "left"
    for report in motion.metadata["plausibility"]:  # read with the left hand
        assert report["final_hand_distance"] <= 0.01 and "hand_object_distance" not in report["failed"]
    # the contact the grasp sampler predicted is on the left hand now
    contact = motion.marker_contact
    assert float(contact[:, MS.left_hand].sum()) > float(contact[:, MS.right_hand].sum())


def test_auto_hand_takes_the_side_the_object_is_on(can):
    from graspgen.pipeline.placement import standing_pose

    joints, _ = standing_pose(can.centroid, 1.0, 0.0)  # facing the object
    turned = joints - joints[0] * torch.tensor([1.0, 1.0, 0.0])
    c, s = math.cos(0.5), math.sin(0.5)  # turn it 0.5 rad counter-clockwise: the object is on its right
    rot = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    base = joints[0] * torch.tensor([1.0, 1.0, 0.0])
    assert choose_hand(can.centroid, turned @ rot.T + base) == "right"
    assert choose_hand(can.centroid, turned @ rot + base) == "left"


@pytest.mark.parametrize(
    "distance,angle", [(1.0, 0.0), (1.0, 90.0), (1.0, 180.0), (1.0, 270.0), (2.5, 45.0), (5.0, 200.0)]
)
def test_the_can_on_its_table(pipe, can, distance, angle):
    _, markers = pipe.standing_start(can, distance, angle)
    motion = _generate(pipe, can, markers, num_samples=1, support=TABLE)
    report = motion.metadata["plausibility"][0]
    inside = (TABLE.signed_distance(motion.markers.double()) < -1e-3).sum(-1)  # recomputed here
    assert int(inside.max()) == 0 and report["support_markers_inside"] == 0
    assert report["final_hand_distance"] <= 0.01
    assert report["heel_skating"] <= 0.15
    bones = bone_lengths(motion.joints[0])  # one body from start to grasp: no bone changes length
    assert float(((bones - bones[0]).abs() / bones[0]).max()) < 1e-3
    assert motion.support_vertices is not None and motion.metadata["support"]["type"] == "box"
    if distance > 1.5:
        assert "walk" in motion.metadata


def test_a_start_5_m_away_walks_at_least_4_s_stepping_all_the_way(pipe, can):
    from graspgen.metrics.functional import foot_steps

    _, markers = pipe.standing_start(can, 5.0, 120.0)
    motion = _generate(pipe, can, markers, num_samples=1, support=TABLE)
    assert (motion.num_frames - 1) / motion.fps >= 4.0
    heels = motion.markers[:, :, MS.heels]
    steps = float(foot_steps(heels, motion.fps)[0])
    walk = motion.metadata["walk"]
    assert steps >= 1.4 * walk["path_length"][0]  # about two steps a metre, all the way
    # no stretch of more than 1.2 s without a swing starting while the pelvis moves
    swings = sorted(s["frames"][0] for s in motion.metadata["steps"][0]["swings"])
    assert max(b - a for a, b in zip(swings, swings[1:])) <= 1.2 * motion.fps
    assert motion.metadata["plausibility"][0]["final_hand_distance"] <= 0.01
    # the pelvis does not sink while walking: the feet keep up with it (regular step dips are 3-4 cm;
    # the walk's last frames turn into the approach's pose, which leans towards the object)
    pelvis_z = motion.joints[0, : walk["walk_frames"][0] - walk["settings"]["blend"], 0, 2]
    assert float(pelvis_z[0] - pelvis_z.min()) < 0.06
    # the heels skate no more than from a start 1 m away on the same side
    _, near = pipe.standing_start(can, 1.0, 120.0)
    short = _generate(pipe, can, near, num_samples=1, support=TABLE)
    skating = motion.metadata["plausibility"][0]["heel_skating"]
    assert skating <= short.metadata["plausibility"][0]["heel_skating"] + 0.03  # measured 0.020 vs 0.0


def test_num_frames_and_duration_set_the_length(pipe, can):
    _, markers = pipe.standing_start(can, 1.0, 0.0)
    assert _generate(pipe, can, markers, num_samples=1, num_frames=91).num_frames == 91
    assert _generate(pipe, can, markers, num_samples=1, duration=1.5).num_frames == 46
    with pytest.raises(ValueError, match="not both"):
        pipe.generate(can, markers, num_frames=61, duration=2.0)
