"""The closed-form pose and shape of the procedural body (graspgen.fitting.procedural_ik)."""

import math

import pytest
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.fitting import fit_betas, solve_pose
from graspgen.fitting.procedural_ik import FIRST_FINGER, euler_within_limits, weighted_kabsch
from graspgen.geometry.rotations import axis_angle_to_matrix, euler_to_matrix


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


def random_bodies(body: ProceduralBody, n: int, seed: int = 0):
    """``n`` bodies in random poses within the joint limits (fingers relaxed) and random shapes."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    mid = body.neutral_angles(n)
    spread = 0.25 * (hi - lo)
    angles = (mid + (torch.rand(n, 52, 3, generator=g) - 0.5) * spread).clamp(lo, hi)
    angles[:, 0] = (torch.rand(n, 3, generator=g) - 0.5) * torch.tensor([0.4, 0.4, 2 * math.pi])
    angles[:, FIRST_FINGER:] = body.neutral[FIRST_FINGER:]
    betas = torch.randn(n, 4, generator=g)
    transl = (torch.rand(n, 3, generator=g) - 0.5) * torch.tensor([2.0, 2.0, 0.1])
    return angles, transl, betas, body.forward_angles(angles, transl, betas)


def test_weighted_kabsch_recovers_a_rotation_and_leans_on_the_prior():
    g = torch.Generator().manual_seed(0)
    rot = axis_angle_to_matrix(torch.randn(5, 3, generator=g))
    src = torch.randn(5, 6, 3, generator=g)
    assert torch.allclose(weighted_kabsch(src, src @ rot.transpose(1, 2), torch.ones(6)), rot, atol=1e-5)
    # one point leaves the twist about it free: the prior decides it
    one = torch.tensor([[[0.0, 0.0, 1.0]]]).expand(5, -1, -1)
    prior = axis_angle_to_matrix(torch.tensor([0.0, 0.0, 1.0])).expand(5, -1, -1)
    fitted = weighted_kabsch(one, one, torch.ones(1), prior * 1e-3)
    assert torch.allclose(fitted, prior, atol=1e-4)
    assert torch.allclose(torch.linalg.det(fitted), torch.ones(5), atol=1e-5)


def test_fit_betas_recovers_the_shape_of_joints(body):
    _, _, betas, out = random_bodies(body, 6)
    fitted = fit_betas(out.joints, body)
    # height, legs and arms are fixed by the bone lengths; girth only through the hips' and
    # collars' sideways offsets, so less tightly
    assert torch.allclose(fitted[:, :3], betas[:, :3], atol=0.03)
    assert torch.allclose(fitted[:, 3], betas[:, 3], atol=0.15)
    off, _, _ = body.scaled_offsets(fitted, len(fitted))
    true, _, _ = body.scaled_offsets(betas, len(betas))
    assert (off[:, :22].norm(dim=-1) - true[:, :22].norm(dim=-1)).abs().max() < 1e-3
    single = fit_betas(out.joints[0], body)
    assert single.shape == (4,) and torch.allclose(single, fitted[0], atol=1e-2)
    with pytest.raises(ValueError, match=r"\(B, 22, 3\)"):
        fit_betas(torch.zeros(3, 21, 3), body)


def test_solve_pose_reproduces_bodies_from_their_joints_and_markers(body):
    angles, transl, betas, out = random_bodies(body, 8, seed=1)
    pose = solve_pose(body, betas, out.joints, out.markers)
    again = pose.forward(body)
    assert (again.joints - out.joints).norm(dim=-1).max() < 1e-3
    assert (again.markers - out.markers).norm(dim=-1).max() < 2e-3
    assert torch.allclose(pose.pelvis(body), out.joints[:, 0], atol=1e-4)
    assert body.within_limits(pose.angles, tol=1e-4)[:, 1:].all()


def test_solve_pose_from_joints_alone_places_every_joint(body):
    _, _, betas, out = random_bodies(body, 4, seed=2)
    again = solve_pose(body, betas, joints=out.joints).forward(body)
    assert (again.joints - out.joints).norm(dim=-1).max() < 5e-3


def test_euler_within_limits_takes_the_branch_the_limits_allow(body):
    shoulder = body.joint_index("left_shoulder")
    limits = body.angle_limits[shoulder]
    angles = torch.tensor([[-0.31, -1.6, -0.3]])  # β past −π/2, inside the shoulder's limits
    assert bool(((angles >= limits[:, 0]) & (angles <= limits[:, 1])).all())
    back = euler_within_limits(euler_to_matrix(angles), limits)
    assert torch.allclose(back, angles, atol=1e-5)
    assert torch.allclose(euler_to_matrix(back), euler_to_matrix(angles), atol=1e-5)


def test_solve_pose_rejects_bad_input(body):
    with pytest.raises(ValueError, match="joints, markers or both"):
        solve_pose(body, torch.zeros(4))
    with pytest.raises(ValueError, match=r"markers must be \(B, 143, 3\)"):
        solve_pose(body, torch.zeros(4), markers=torch.zeros(2, 79, 3))
