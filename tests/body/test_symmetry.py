"""Left/right permutations of markers and joints, and the procedural pose mirrored through x = 0."""

from __future__ import annotations

import pytest
import torch

from graspgen.body.joints import JOINT_NAMES
from graspgen.body.markers import load_marker_set
from graspgen.body.procedural import ALL_JOINT_NAMES, NUM_ALL_JOINTS, ProceduralBody
from graspgen.body.symmetry import (
    joint_mirror_permutation,
    marker_mirror_permutation,
    mirror_procedural_angles,
    procedural_joint_mirror_permutation,
)
from graspgen.geometry.rotations import euler_to_matrix

S = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody().double()


def random_pose(body, n: int, seed: int):
    g = torch.Generator().manual_seed(seed)
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    angles = lo + (hi - lo) * torch.rand(n, NUM_ALL_JOINTS, 3, generator=g, dtype=torch.float64)
    transl = 0.5 * torch.randn(n, 3, generator=g, dtype=torch.float64)
    betas = torch.randn(n, 4, generator=g, dtype=torch.float64)
    return angles, transl, betas


@pytest.mark.parametrize(
    "perm", [marker_mirror_permutation(), marker_mirror_permutation("f0_p5"), joint_mirror_permutation()]
)
def test_permutations_are_involutive_bijections(perm):
    n = len(perm)
    assert perm.dtype == torch.long
    assert sorted(perm.tolist()) == list(range(n))
    assert torch.equal(perm[perm], torch.arange(n))


def test_procedural_joint_permutation_is_an_involution_by_name():
    perm = procedural_joint_mirror_permutation()
    assert len(perm) == 52 and torch.equal(perm[perm], torch.arange(52))
    for i, j in enumerate(perm.tolist()):
        name, other = ALL_JOINT_NAMES[i], ALL_JOINT_NAMES[j]
        assert other == name.replace("left_", "@").replace("right_", "left_").replace("@", "right_")
    # the 22 body joints are the first 22 and map among themselves
    assert torch.equal(perm[:22], joint_mirror_permutation())


def test_marker_pairs_named_in_the_conventions():
    perm = marker_mirror_permutation()
    ms = load_marker_set()
    assert perm.shape == (143,)
    pairs = {9: 25, 40: 43}  # heels, toes (docs/conventions.md)
    for a, b in pairs.items():
        assert perm[a] == b and perm[b] == a
    # left palm 99–120 ↔ right palm 121–142, in order; left fingers 49–63 ↔ right 64–78
    assert perm[99:121].tolist() == list(range(121, 143))
    assert sorted(perm[49:64].tolist()) == list(range(64, 79))
    assert set(perm[ms.left_hand].tolist()) == set(ms.right_hand.tolist())
    by_name = {ms.names[i]: ms.names[int(perm[i])] for i in range(143)}
    for a, b in (("LIDX3", "RIDX3"), ("LTHM1", "RTHM1"), ("LEYE2", "REYE2"), ("LFHD", "RFHD"), ("CHN1", "CHN2")):
        assert by_name[a] == b and by_name[b] == a
    # central markers stay; the mouth ring pairs across the middle (MTH3, MTH7 on it)
    for name in ("C7", "CLAV", "STRN", "T10", "MFWT", "MBWT", "ARIEL", "MTH3", "MTH7"):
        assert by_name[name] == name
    assert by_name["MTH1"] == "MTH5" and by_name["MTH2"] == "MTH4" and by_name["MTH6"] == "MTH8"


def test_cached_permutation_is_returned_as_a_fresh_copy():
    perm = marker_mirror_permutation()
    perm[0] = 5
    assert marker_mirror_permutation()[0] == 0


@pytest.mark.parametrize("pose", ["rest", "neutral"])
def test_mirrored_symmetric_poses_are_the_permuted_poses(body, pose):
    angles = torch.zeros(3, NUM_ALL_JOINTS, 3, dtype=torch.float64) if pose == "rest" else body.neutral_angles(3)
    betas = torch.randn(3, 4, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    out = body.forward_angles(angles.double(), betas=betas)
    reflect = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    markers, joints = out.markers * reflect, out.all_joints * reflect
    assert (markers[:, marker_mirror_permutation()] - out.markers).abs().max() <= 1e-5
    assert (joints[:, procedural_joint_mirror_permutation()] - out.all_joints).abs().max() <= 1e-5
    assert (out.joints[:, joint_mirror_permutation()] * reflect - out.joints).abs().max() <= 1e-5


def test_a_wrong_permutation_would_fail_the_rest_pose_check(body):
    # the identity (no swap) is far off: the check above is not vacuous
    out = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3, dtype=torch.float64))
    reflect = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    assert (out.markers * reflect - out.markers).abs().max() > 0.1


def test_mirrored_angles_drive_the_mirrored_body(body):
    angles, transl, betas = random_pose(body, 32, seed=0)
    out = body.forward_angles(angles, transl, betas)
    reflect = torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64)
    mirrored = body.forward_angles(mirror_procedural_angles(angles), transl * reflect, betas)
    m_perm, j_perm = marker_mirror_permutation(), procedural_joint_mirror_permutation()
    assert (mirrored.markers - (out.markers * reflect)[:, m_perm]).abs().max() <= 1e-5
    assert (mirrored.all_joints - (out.all_joints * reflect)[:, j_perm]).abs().max() <= 1e-5
    # global bone rotations: S G S for the counterpart bone
    assert (mirrored.rotations - (S @ out.rotations @ S)[:, j_perm]).abs().max() <= 1e-9


def test_mirrored_angles_are_the_conjugated_rotations(body):
    angles, _, _ = random_pose(body, 8, seed=2)
    m = mirror_procedural_angles(angles)
    perm = procedural_joint_mirror_permutation()
    expected = (S @ euler_to_matrix(angles) @ S)[:, perm]
    assert (euler_to_matrix(m) - expected).abs().max() <= 1e-12
    assert torch.equal(mirror_procedural_angles(m), angles)  # involution, exact
    assert bool(body.within_limits(m).all())  # the limits mirror the same way


def test_mirror_keeps_leading_shape_and_dtype(body):
    angles = random_pose(body, 6, seed=3)[0].float().reshape(2, 3, NUM_ALL_JOINTS, 3)
    out = mirror_procedural_angles(angles)
    assert out.shape == angles.shape and out.dtype == torch.float32


@pytest.mark.parametrize("shape", [(52,), (22, 3), (4, 52, 4)])
def test_mirror_angles_rejects_other_shapes(shape):
    with pytest.raises(ValueError, match=r"\(\.\.\., 52, 3\)"):
        mirror_procedural_angles(torch.zeros(shape))


def test_joint_names_pair_left_with_right():
    perm = joint_mirror_permutation()
    for i, j in enumerate(perm.tolist()):
        a, b = JOINT_NAMES[i], JOINT_NAMES[j]
        if a.startswith("left_"):
            assert b == "right_" + a[5:]
        elif a.startswith("right_"):
            assert b == "left_" + a[6:]
        else:
            assert a == b
