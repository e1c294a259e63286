"""One body from start to grasp (graspgen.refine.motion.compose_motion)."""

import math

import pytest
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.fitting import ProceduralPose
from graspgen.geometry.interpolation import linear_interpolation
from graspgen.metrics import functional as MF
from graspgen.metrics.plausibility import bone_lengths
from graspgen.refine import compose_motion, person_poses, settle_pose

T = 61


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


def endpoints(body: ProceduralBody, distance: float = 1.0, turn: float = 0.6) -> tuple[ProceduralPose, ProceduralPose]:
    """A relaxed start and a bent-forward, arm-out end ``distance`` m ahead and turned by ``turn``
    (one shape), knees a little bent (the pelvis 1.5 / 3 cm below the straight-legged rest)."""
    betas = torch.tensor([[0.5, -0.3, 0.2, 0.1]])
    start = body.neutral_angles(1)
    for side in ("left", "right"):  # a standing body's knees are not locked straight
        start[:, body.joint_index(f"{side}_hip"), 0] = 0.15
        start[:, body.joint_index(f"{side}_knee"), 0] = -0.3
        start[:, body.joint_index(f"{side}_ankle"), 0] = 0.15
    end = start.clone()
    end[:, 0, 2] = turn
    end[:, body.joint_index("spine2"), 0] = -0.3
    end[:, body.joint_index("right_shoulder")] = torch.tensor([0.0, 0.4, 1.2])
    end_transl = torch.tensor([[-distance * math.sin(0.3), distance * math.cos(0.3), -0.03]])
    return (
        ProceduralPose(start, torch.tensor([[0.0, 0.0, -0.015]]), betas),
        ProceduralPose(end, end_transl, betas),
    )


def glide(body, start, end):
    """The motion a mean-regressing model gives: joints and markers straight from start to end,
    ``(1, T, ·, 3)``."""
    a, b = start.forward(body), end.forward(body)
    joints = linear_interpolation(a.joints, b.joints, T)
    markers = linear_interpolation(a.markers, b.markers, T)
    return joints, markers


def test_the_motion_starts_and_ends_in_the_given_poses_with_one_body(body):
    start, end = endpoints(body)
    joints, markers = glide(body, start, end)
    motion = compose_motion(body, joints, start, end, markers=markers)
    first, last = settle_pose(body, start).forward(body), settle_pose(body, end).forward(body)
    assert torch.allclose(motion.markers[0, 0], first.markers[0], atol=1e-4)
    assert torch.allclose(motion.markers[0, -1], last.markers[0], atol=1e-4)
    # settling only re-solves the legs onto the pose's own feet: the same body, to float round-off
    assert torch.allclose(first.markers, start.forward(body).markers, atol=1e-3)
    lengths = bone_lengths(motion.joints[0])
    assert (lengths - lengths[0]).abs().max() < 1e-4  # every frame the same person
    assert motion.markers.shape == (1, T, 143, 3) and motion.angles.shape == (1, T, 52, 3)


def test_a_gliding_motion_gets_planted_alternating_feet(body):
    start, end = endpoints(body, distance=1.2)
    joints, markers = glide(body, start, end)
    heels = body.marker_set.heels
    before = MF.foot_skating(markers[:, :, heels])
    motion = compose_motion(body, joints, start, end, markers=markers)
    after_heels = motion.markers[:, :, heels]
    assert before > 0.5 and MF.foot_skating(after_heels) < 0.2
    assert MF.heel_contact(after_heels) == 1.0
    steps = motion.plans[0].steps
    assert len(steps) >= 2 and {s[0] for s in steps} == {0, 1}
    assert MF.foot_steps(after_heels)[0] == len(steps)
    # a planted foot's ankle stays where it landed
    ankles = motion.joints[0, :, [7, 8]]
    planted = motion.planted[0]
    still = planted[1:] & planted[:-1]
    assert (ankles[1:] - ankles[:-1]).norm(dim=-1)[still].max() < 1e-4


def test_first_feet_are_honoured_and_bad_input_is_refused(body):
    start, end = endpoints(body)
    joints, markers = glide(body, start, end)
    two = compose_motion(body, joints.expand(2, -1, -1, -1), start, end, first_foot=[0, 1])
    assert [p.first_foot for p in two.plans] == [0, 1]
    other = ProceduralPose(end.angles, end.transl, end.betas + 1)
    with pytest.raises(ValueError, match="share betas"):
        compose_motion(body, joints, start, other)
    with pytest.raises(ValueError, match=r"\(K, T, 22, 3\)"):
        compose_motion(body, joints[0], start, end)


def test_person_poses_share_the_start_pose_shape(body):
    start, end = endpoints(body)
    a, b = start.forward(body), end.forward(body)
    s, e = person_poses(body, a.joints, a.markers, b.joints, b.markers)
    assert torch.equal(s.betas, e.betas)
    assert torch.allclose(s.betas, start.betas, atol=0.05)
    assert (e.forward(body).joints - b.joints).norm(dim=-1).max() < 2e-3
