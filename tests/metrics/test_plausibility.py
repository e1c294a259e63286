import numpy as np
import pytest
import torch

from graspgen.body.joints import JOINT_PARENTS
from graspgen.data.cache import GraspPoseCache, MotionCache
from graspgen.metrics.plausibility import (
    BONES,
    BodyReference,
    bone_length_deviation,
    bone_lengths,
    check_motion,
    foot_height,
    pelvis_speed,
    shoulder_width,
)


def test_bone_lengths_against_a_loop():
    joints = torch.randn(3, 22, 3, generator=torch.Generator().manual_seed(0))
    expected = [
        [float(np.linalg.norm(j[c] - j[p])) for c, p in enumerate(JOINT_PARENTS) if p >= 0] for j in joints.numpy()
    ]
    torch.testing.assert_close(bone_lengths(joints), torch.tensor(expected))
    assert len(BONES) == 21
    torch.testing.assert_close(shoulder_width(joints), (joints[:, 16] - joints[:, 17]).norm(dim=-1))


def test_short_bones_are_measured_against_20_cm():
    ref = torch.tensor([0.10, 0.40])
    dev = bone_length_deviation(torch.tensor([0.115, 0.46]), ref)
    torch.testing.assert_close(dev, torch.tensor([0.015 / 0.2, 0.15]))


def test_pelvis_speed_and_foot_height():
    joints = torch.zeros(1, 4, 22, 3)
    joints[0, :, 0, 0] = torch.tensor([0.0, 0.1, 0.2, 0.4])
    torch.testing.assert_close(pelvis_speed(joints, fps=10.0), torch.tensor([[1.0, 1.0, 2.0]]))
    markers = torch.ones(2, 143, 3)
    markers[1, 40, 2] = 0.02  # LTOE
    torch.testing.assert_close(foot_height(markers), torch.tensor([1.0, 0.02]))


@pytest.fixture(scope="module")
def clip_and_reference(synthetic_cache_dir):
    root = synthetic_cache_dir
    clips = MotionCache.open(f"{root}/grasp_motion")
    q = clips.sequences[0]
    rows = slice(q["start"], q["start"] + q["length"])
    joints = torch.from_numpy(np.array(clips.joints[rows]))[None]
    markers = torch.from_numpy(np.array(clips.markers[rows]))[None]
    poses = GraspPoseCache.open(f"{root}/grasp_pose")
    oid = [o["name"] for o in poses.objects].index(q["object"])
    r = torch.from_numpy(np.array(clips.object_rotation[rows][-1]))
    t = torch.from_numpy(np.array(clips.object_transl[rows][-1]))
    points = torch.from_numpy(np.array(poses.object_points[oid])) @ r.T + t
    normals = torch.from_numpy(np.array(poses.object_normals[oid])) @ r.T
    reference = BodyReference.from_motion_cache(
        f"{root}/motion", grasp_motion_dir=f"{root}/grasp_motion", grasp_pose_dir=f"{root}/grasp_pose"
    )
    return joints, markers, points, normals, reference


def test_recorded_motions_pass_and_broken_ones_fail(clip_and_reference):
    joints, markers, points, normals, ref = clip_and_reference
    assert 0.3 < ref.shoulder_width < 0.5 and 0.0 < ref.foot_height < 0.08 and ref.max_pelvis_speed > 0.3
    (good,) = check_motion(joints, markers, points, normals, ref)
    assert good["failed"] == [], good
    assert good["final_hand_distance"] < 0.01 and good["body_markers_inside"] == 0

    pelvis = joints[:, :, :1] * torch.tensor([1.0, 1.0, 0.0])
    grown = check_motion((joints - pelvis) * 1.3 + pelvis, (markers - pelvis) * 1.3 + pelvis, points, normals, ref)[0]
    assert {"bone_lengths", "shoulder_width"} <= set(grown["failed"]) and grown["bone_length_error"] > 0.25
    up = torch.tensor([0.0, 0.0, 0.2])
    floating = check_motion(joints + up, markers + up, points, normals, ref)[0]
    assert {"floating_start", "floating_end"} <= set(floating["failed"])
    away = torch.tensor([0.3, 0.0, 0.0])
    moved = check_motion(joints, markers, points + away, normals, ref)[0]
    assert "hand_object_distance" in moved["failed"]
    stuck = markers.clone()
    stuck[0, -1, 5] = points.mean(0)  # a body marker at the object's centre
    assert "body_inside_object" in check_motion(joints, stuck, points, normals, ref)[0]["failed"]
    fast = joints.clone()
    fast[0, 30:] += torch.tensor([1.5, 0.0, 0.0])  # a 1.5 m jump between two frames
    assert "pelvis_speed" in check_motion(fast, markers, points, normals, ref)[0]["failed"]
