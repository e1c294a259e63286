"""Sampled grasps refined on the procedural body (graspgen.refine.grasp.refine_grasps)."""

import pytest
import torch

from graspgen.body.procedural import ProceduralBody
from graspgen.geometry.surface import smooth_signed_distance
from graspgen.refine import GraspRefinement, refine_grasps

RADIUS = 0.05


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


def sphere(centre: torch.Tensor, n: int = 2048):
    """Surface points and normals of a sphere (a Fibonacci lattice)."""
    i = torch.arange(n, dtype=torch.float32) + 0.5
    phi = torch.acos(1 - 2 * i / n)
    theta = torch.pi * (1 + 5**0.5) * i
    normals = torch.stack([phi.sin() * theta.cos(), phi.sin() * theta.sin(), phi.cos()], -1)
    return centre + RADIUS * normals, normals


def reaching_body(body: ProceduralBody, depth: float):
    """A body standing with its right arm forward and a sphere placed so that the palm is
    ``depth`` inside it: ``(markers, joints, centre)``."""
    angles = body.neutral_angles(1)
    angles[:, body.joint_index("right_shoulder")] = torch.tensor([0.0, 0.3, 1.3])
    angles[:, body.joint_index("right_elbow")] = torch.tensor([0.0, 0.0, 0.3])
    for side in ("left", "right"):
        angles[:, body.joint_index(f"{side}_knee"), 0] = -0.2
        angles[:, body.joint_index(f"{side}_hip"), 0] = 0.1
        angles[:, body.joint_index(f"{side}_ankle"), 0] = 0.1
    out = body.forward_angles(angles, torch.tensor([[0.0, 0.0, -0.01]]))
    palm = out.markers[0, body.marker_set.groups["right_palm"]].mean(0)
    facing = -out.rotations[0, body.joint_index("right_wrist"), :, 2]  # the palm's outward normal
    return out.markers, out.joints, palm + facing * (RADIUS - depth)


def test_a_hand_inside_an_object_comes_out_onto_its_surface(body):
    markers, joints, centre = reaching_body(body, depth=0.02)
    points, normals = sphere(centre)
    hand = body.marker_set.right_hand
    contact = torch.zeros(1, 143)
    contact[0, body.marker_set.groups["right_palm"]] = 0.9
    before = (markers[0, hand] - centre).norm(dim=-1) - RADIUS
    assert before.min() < -0.015  # the palm starts 2 cm deep
    refined = refine_grasps(body, markers, joints, contact, points, normals, torch.zeros(4))
    d = (refined.markers[0] - centre).norm(dim=-1) - RADIUS  # the exact sphere distance
    settings = GraspRefinement()
    assert d[hand].min() > -0.002  # out (the margin is 1.5 mm outside, to the point cloud's accuracy)
    assert (d[hand].abs() < 0.003).sum() >= 3  # and touching (a flat palm on a 5 cm sphere: a few of its markers)
    others = torch.ones(143, dtype=torch.bool)
    for group in ("fingers", "palm", "hand"):
        others[body.marker_set.groups[group]] = False
    assert d[others].min() > 0.0
    # the rest of the body stays near the sample; the feet stand flat on the floor
    moved = (refined.markers[0] - markers[0]).norm(dim=-1)
    assert moved[body.marker_set.groups["head"]].max() < 0.03
    ankles = refined.joints[0, [7, 8]]
    assert torch.allclose(ankles[:, 2], torch.full((2,), 0.08), atol=1e-3)
    assert refined.contact_markers[0, hand].sum() >= settings.touch


def test_no_steps_keeps_the_closed_form_pose_on_the_floor(body):
    markers, joints, centre = reaching_body(body, depth=-0.01)
    points, normals = sphere(centre)
    refined = refine_grasps(
        body, markers, joints, torch.zeros(1, 143), points, normals, torch.zeros(4), GraspRefinement(steps=0)
    )
    assert torch.allclose(refined.markers, refined.initial_markers, atol=1e-5)
    moved = (refined.markers - markers).norm(dim=-1)[0]
    legs = body.marker_set.groups["feet"].tolist() + [body.marker_set.index(f"{s}{n}") for s in "LR" for n in (
        "KNE", "KNI", "SHN", "THI", "ANK", "HEL")]  # fmt: skip
    upper = torch.ones(143, dtype=torch.bool)
    upper[legs] = False
    assert moved[upper].max() < 0.005 and moved.max() < 0.03  # only the legs move, onto the floor


def test_smooth_signed_distance_follows_the_sphere():
    centre = torch.tensor([0.0, 0.0, 1.0])
    points, normals = sphere(centre)
    g = torch.Generator().manual_seed(0)
    direction = torch.nn.functional.normalize(torch.randn(200, 3, generator=g), dim=-1)
    depth = (torch.rand(200, generator=g) - 0.5) * 0.02  # ±1 cm around the surface
    query = centre + direction * (RADIUS + depth[:, None])
    d = smooth_signed_distance(query[None], points[None], normals[None])[0]
    assert (d - depth).abs().max() < 1.5e-3
    assert (torch.sign(d) == torch.sign(depth))[depth.abs() > 2e-3].all()
