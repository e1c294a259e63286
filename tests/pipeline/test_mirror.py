"""Mirroring scenes and motions through a start body's sagittal plane (left-hand grasps)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
import trimesh

from graspgen.body.joints import body_forward
from graspgen.body.procedural import NUM_ALL_JOINTS, ProceduralBody
from graspgen.body.symmetry import (
    joint_mirror_permutation,
    marker_mirror_permutation,
    procedural_joint_mirror_permutation,
)
from graspgen.geometry.rotations import euler_to_matrix, rotation_about_z
from graspgen.pipeline.mirror import (
    SagittalMirror,
    mirror_joints,
    mirror_markers,
    mirror_motion,
    mirror_object,
    mirror_procedural_params,
    mirror_start,
    rewind_faces,
)
from graspgen.pipeline.motion import GraspMotion
from graspgen.pipeline.objects import GraspObject
from graspgen.pipeline.placement import soft_standing_body, standing_pose

S = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody().double()


def random_mirror(seed: int) -> SagittalMirror:
    g = torch.Generator().manual_seed(seed)
    a = float(torch.rand((), generator=g)) * 2 * math.pi
    origin = torch.randn(3, generator=g, dtype=torch.float64)
    return SagittalMirror(origin, torch.tensor([math.cos(a), math.sin(a)]))


def random_params(body, k: int, t: int, seed: int):
    """Angles within the limits, a pelvis heading that turns smoothly over the frames (its first
    frame in (−π, π]), random displacements and shapes."""
    g = torch.Generator().manual_seed(seed)
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    angles = lo + (hi - lo) * torch.rand(k, t, NUM_ALL_JOINTS, 3, generator=g, dtype=torch.float64)
    start = (torch.rand(k, 1, generator=g, dtype=torch.float64) * 2 - 1) * math.pi
    angles[..., 0, 2] = start + 0.8 * torch.linspace(0, 1, t, dtype=torch.float64)  # may pass ±π
    transl = torch.randn(k, t, 3, generator=g, dtype=torch.float64) * torch.tensor([1.0, 1.0, 0.05]).double()
    betas = torch.randn(k, 4, generator=g, dtype=torch.float64)
    return {"angles": angles, "transl": transl, "betas": betas}


def fk(body, params):
    k, t = params["angles"].shape[:2]
    betas = params["betas"][:, None].expand(k, t, -1).reshape(k * t, -1)
    out = body.forward_angles(
        params["angles"].reshape(k * t, NUM_ALL_JOINTS, 3), params["transl"].reshape(k * t, 3), betas
    )
    return out, k, t


# ---- the plane ---------------------------------------------------------------------------------


def test_reflection_is_an_involution_and_the_plane_is_fixed():
    m = random_mirror(0)
    x = torch.randn(50, 7, 3, dtype=torch.float64)
    assert (m.points(m.points(x)) - x).abs().max() <= 1e-12
    assert (m.vectors(m.vectors(x)) - x).abs().max() <= 1e-12
    # points of the plane (origin + along the heading + any height) stay put
    h = torch.cat([m.heading, torch.zeros(1, dtype=torch.float64)])
    on = (
        m.origin
        + torch.randn(20, 1, dtype=torch.float64) * h
        + torch.randn(20, 1, dtype=torch.float64) * torch.tensor([0, 0, 1.0])
    )
    assert (m.points(on) - on).abs().max() <= 1e-12
    # the normal (the body's right) flips; distances and heights are kept
    assert (m.vectors(m.normal) + m.normal).abs().max() <= 1e-12
    assert torch.allclose(torch.cdist(m.points(x[0]), m.points(x[0])), torch.cdist(x[0], x[0]))
    assert torch.allclose(m.points(x)[..., 2], x[..., 2])


def test_matrix_is_a_turned_x_reflection_and_yaw_offset_matches():
    m = random_mirror(1)
    phi = m.normal_angle
    rz = rotation_about_z(torch.tensor(phi, dtype=torch.float64))
    assert (m.matrix - rz @ S @ rz.T).abs().max() <= 1e-12
    assert abs(float(torch.linalg.det(m.rotation)) + 1) <= 1e-12
    for gamma in (-2.0, 0.3, 3.0):
        turned = m.matrix @ rotation_about_z(torch.tensor(gamma, dtype=torch.float64)) @ S
        expected = rotation_about_z(torch.tensor(m.yaw_offset - gamma, dtype=torch.float64))
        assert (turned - expected).abs().max() <= 1e-12
    x = torch.randn(9, 3, dtype=torch.float64)
    assert (m.points(x) - ((x - m.origin) @ m.matrix.T + m.origin)).abs().max() <= 1e-12


def test_facing_plus_y_at_the_origin_is_the_x_reflection():
    m = SagittalMirror(torch.zeros(3), torch.tensor([0.0, 2.0]))  # heading normalised
    assert torch.allclose(m.heading, torch.tensor([0.0, 1.0], dtype=torch.float64))
    x = torch.randn(5, 3)
    assert x.dtype == m.points(x).dtype
    assert torch.allclose(m.points(x), x * torch.tensor([-1.0, 1.0, 1.0]))


def test_bad_planes_are_refused():
    with pytest.raises(ValueError, match="heading"):
        SagittalMirror(torch.zeros(3), torch.zeros(2))
    with pytest.raises(ValueError, match=r"origin must be 3 finite"):
        SagittalMirror(torch.zeros(2), torch.tensor([0.0, 1.0]))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        random_mirror(0).points(torch.zeros(4, 2))
    with pytest.raises(ValueError, match=r"\(22, 3\) or \(S, 22, 3\)"):
        SagittalMirror.from_start(torch.zeros(143, 3))


def test_dict_round_trip_and_same_plane():
    m = random_mirror(3)
    again = SagittalMirror.from_dict(m.to_dict())
    assert again.same_plane(m) and SagittalMirror(m.origin, -m.heading).same_plane(m)
    assert not random_mirror(4).same_plane(m)


@pytest.mark.parametrize("place", [(0.0, 0.0, 1.0, 0.0), (1.5, -0.7, 1.2, 130.0), (-2.0, 3.0, 0.8, -75.0)])
def test_from_start_maps_a_standing_body_onto_itself(place):
    cx, cy, distance, angle = place
    joints, markers = standing_pose(torch.tensor([cx, cy, 0.9]), distance, angle, soft_standing_body())
    m = SagittalMirror.from_start(joints)
    assert torch.allclose(m.origin[:2], joints[0, :2].double(), atol=1e-6)
    assert torch.allclose(m.heading, body_forward(joints)[:2].double(), atol=1e-6)
    mj, mm = mirror_start(joints[None], markers[None], m)
    assert mj.dtype == joints.dtype and mj.shape == (1, 22, 3) and mm.shape == (1, 143, 3)
    assert (mj[0] - joints).abs().max() <= 1e-5
    assert (mm[0] - markers).abs().max() <= 1e-5
    # a batch of starts: the first defines the plane
    assert SagittalMirror.from_start(torch.stack([joints, joints + 1])).same_plane(m)
    assert mirror_start(joints, None, m)[1] is None


def test_from_start_of_a_turned_body_is_not_the_x_plane():
    joints, markers = standing_pose(torch.tensor([1.0, 2.0, 0.9]), 1.0, 40.0)
    wrong = SagittalMirror(torch.zeros(3), torch.tensor([0.0, 1.0]))
    assert (mirror_markers(markers, wrong) - markers).abs().max() > 0.1


# ---- the procedural body -----------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_kinematics_of_mirrored_params_is_the_mirrored_motion(body, seed):
    m = random_mirror(10 + seed)
    params = random_params(body, 3, 6, seed)
    mirrored = mirror_procedural_params(params, m)
    out, k, t = fk(body, params)
    out_m, _, _ = fk(body, mirrored)
    assert (out_m.joints - mirror_joints(out.joints, m)).abs().max() <= 1e-5
    assert (out_m.markers - mirror_markers(out.markers, m)).abs().max() <= 1e-5
    # the global rotations are M G S of the counterpart bone (computed another way)
    perm = procedural_joint_mirror_permutation()
    assert (out_m.rotations - (m.matrix @ out.rotations @ S)[:, perm]).abs().max() <= 1e-9
    assert torch.equal(mirrored["betas"], params["betas"])
    # within the limits (all but the root, whose yaw is unwrapped); the heading turns back smoothly
    assert bool(body.within_limits(mirrored["angles"])[..., 1:].all())
    yaw, yaw_m = params["angles"][..., 0, 2], mirrored["angles"][..., 0, 2]
    assert torch.allclose(yaw_m.diff(dim=1), -yaw.diff(dim=1), atol=1e-12)
    assert bool(((yaw_m[:, 0] > -math.pi) & (yaw_m[:, 0] <= math.pi)).all())


def test_mirrored_capsule_skin_is_the_reflected_skin(body):
    """The surface GraspMotion.sample rebuilds from mirrored params is the mirror of the original
    (capsules compared as sets: each reflected capsule is one of the mirrored body's, matched one to one)."""
    m = random_mirror(5)
    params = random_params(body, 1, 2, seed=7)
    out, k, t = fk(body, params)
    out_m, _, _ = fk(body, mirror_procedural_params(params, m))
    betas = params["betas"].expand(2, -1)
    s, e, r = body.capsules(out.all_joints, out.rotations, betas)
    sm, em, rm = body.capsules(out_m.all_joints, out_m.rotations, betas)
    s, e = m.points(s), m.points(e)
    for b in range(2):
        # a capsule across the body (pelvis, chest) runs the other way once mirrored
        ends_m = torch.cat([sm[b], em[b]], -1)
        forward = torch.cdist(torch.cat([s[b], e[b]], -1), ends_m)
        backward = torch.cdist(torch.cat([e[b], s[b]], -1), ends_m)
        d = torch.minimum(forward, backward) + (r[b][:, None] - rm[b][None]).abs()
        assert d.min(dim=1).values.max() <= 1e-5
        assert len(set(d.argmin(dim=1).tolist())) == len(r[b])


def test_mirrored_params_refuse_unknown_keys():
    with pytest.raises(ValueError, match="global_orient"):
        mirror_procedural_params({"global_orient": torch.zeros(1, 2, 3)}, random_mirror(0))


# ---- objects -----------------------------------------------------------------------------------


def test_mirrored_object_faces_outward_and_keeps_its_name():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    mesh.vertices *= [1.0, 1.6, 0.7]  # not symmetric about the plane
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.6, [0.2, 0.3, 1.0]))
    mesh.apply_translation([0.4, -0.2, 0.9])
    obj = GraspObject.from_mesh(mesh, num_points=600, name="egg")
    m = random_mirror(2)
    mo = mirror_object(obj, m)
    assert mo.name == "egg" and mo.faces.dtype == torch.long and mo.points.dtype == obj.points.dtype
    out = trimesh.Trimesh(mo.vertices.double().numpy(), mo.faces.numpy(), process=False)
    assert out.is_winding_consistent and out.volume > 0
    assert out.volume == pytest.approx(mesh.volume, rel=1e-5)
    # face normals of the re-wound mesh are the reflected face normals of the original
    expected = m.vectors(torch.from_numpy(np.array(mesh.face_normals)))
    assert np.abs(out.face_normals - expected.numpy()).max() <= 1e-5
    # without re-winding the reflected mesh would face inward: the test above is not vacuous
    flipped = trimesh.Trimesh(mo.vertices.double().numpy(), obj.faces.numpy(), process=False)
    assert flipped.volume < 0
    # point normals still point away from the centre of the (convex) object
    assert bool((((mo.points - mo.centroid) * mo.normals).sum(-1) > 0).all())
    assert torch.allclose(mo.points, m.points(obj.points)) and torch.allclose(mo.normals.norm(dim=-1), torch.ones(600))
    back = mirror_object(mo, m)
    assert (back.points - obj.points).abs().max() <= 1e-6 and torch.equal(back.faces, obj.faces)


def test_rewind_faces_rejects_non_triangles():
    assert rewind_faces(torch.tensor([[0, 1, 2]])).tolist() == [[0, 2, 1]]
    with pytest.raises(ValueError, match=r"\(F, 3\)"):
        rewind_faces(torch.zeros(4, 4, dtype=torch.long))


# ---- motions -----------------------------------------------------------------------------------


def build_motion(body, seed: int = 0, k: int = 2, t: int = 5, cls=GraspMotion, **extra) -> GraspMotion:
    g = torch.Generator().manual_seed(seed)
    params = random_params(body, k, t, seed)
    out, _, _ = fk(body, params)
    markers = out.markers.reshape(k, t, 143, 3).float()
    joints = out.joints.reshape(k, t, 22, 3).float()
    mesh = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    mesh.apply_translation([0.5, 0.2, 0.8])
    p = 64
    steps = [
        {"first_foot": "left", "swings": [{"foot": "left", "frames": [0, 2]}, {"foot": "right", "frames": [2, 4]}]},
        {"first_foot": None, "swings": []},
    ]
    return cls(
        markers=markers,
        joints=joints,
        grasp_markers=markers[:, -1].clone(),
        grasp_joints=joints[:, -1].clone(),
        marker_contact=torch.rand(k, 143, generator=g),
        object_contact=torch.rand(k, p, generator=g),
        object_points=torch.rand(p, 3, generator=g),
        start_joints=joints[:, 0].clone(),
        object_vertices=torch.from_numpy(np.asarray(mesh.vertices, dtype=np.float32)),
        object_faces=torch.from_numpy(np.asarray(mesh.faces, dtype=np.int64)),
        metadata={"steps": steps, "object": "box", "scores": [1.0, 2.0]},
        body_model="procedural",
        body_params={n: v.float() for n, v in params.items()},
        **extra,
    )


def assert_same(a, b, tol=1e-5):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, torch.Tensor):
            assert x.shape == y.shape and x.dtype == y.dtype, f.name
            assert (x.double() - y.double()).abs().max() <= tol, f.name
        elif isinstance(x, dict) and f.name == "body_params":
            assert x.keys() == y.keys()
            for n in x:
                assert (x[n].double() - y[n].double()).abs().max() <= tol, n
        else:
            assert x == y, f.name


def test_mirror_motion_twice_is_the_motion(body):
    motion = build_motion(body)
    m = random_mirror(6)
    once = mirror_motion(motion, m)
    assert once.metadata["mirror"] == m.to_dict() and "mirror" not in motion.metadata
    assert_same(mirror_motion(once, m), motion)


def test_mirrored_motion_is_consistent(body):
    motion = build_motion(body, seed=1)
    m = random_mirror(7)
    mm = mirror_motion(motion, m)
    # forward kinematics of the mirrored parameters is the mirrored motion
    out, k, t = fk(body, {n: v.double() for n, v in mm.body_params.items()})
    assert (out.markers.reshape(k, t, 143, 3) - mm.markers.double()).abs().max() <= 1e-5
    assert (out.joints.reshape(k, t, 22, 3) - mm.joints.double()).abs().max() <= 1e-5
    # fields computed another way
    mp, jp = marker_mirror_permutation(), joint_mirror_permutation()
    refl = lambda x: (x.double() - m.origin) @ m.matrix.T + m.origin  # noqa: E731
    assert (mm.grasp_markers.double() - refl(motion.grasp_markers)[:, mp]).abs().max() <= 1e-5
    assert (mm.start_joints.double() - refl(motion.start_joints)[:, jp]).abs().max() <= 1e-5
    assert torch.equal(mm.marker_contact[:, mp], motion.marker_contact)
    assert torch.equal(mm.object_contact, motion.object_contact)
    assert (mm.object_points.double() - refl(motion.object_points)).abs().max() <= 1e-6
    mesh = trimesh.Trimesh(mm.object_vertices.double().numpy(), mm.object_faces.numpy(), process=False)
    assert mesh.volume == pytest.approx(0.1 * 0.2 * 0.3, rel=1e-4)
    # the right wrist of the mirrored motion is where the left wrist was: a left-hand grasp
    assert (mm.grasp_joints[:, 21].double() - refl(motion.grasp_joints[:, 20])).abs().max() <= 1e-5
    # metadata: feet swapped, the original untouched
    steps = mm.metadata["steps"]
    assert steps[0]["first_foot"] == "right" and [s["foot"] for s in steps[0]["swings"]] == ["right", "left"]
    assert steps[0]["swings"][0]["frames"] == [0, 2] and steps[1] == {"first_foot": None, "swings": []}
    assert motion.metadata["steps"][0]["first_foot"] == "left" and "hand" not in mm.metadata
    assert mm.metadata["object"] == "box" and mm.metadata["scores"] == [1.0, 2.0]
    # the procedural surface sample() rebuilds works on the mirrored motion
    assert mm.sample(0)["body_vertices"].shape[0] == motion.num_frames


def test_mirror_motion_carries_extra_fields_by_name(body):
    @dataclasses.dataclass
    class WithSupport(GraspMotion):
        support_vertices: torch.Tensor | None = None
        support_faces: torch.Tensor | None = None
        support_normals: torch.Tensor | None = None
        support_kind: str = "table"
        support_height: torch.Tensor | None = None

    box = trimesh.creation.box(extents=(1.0, 0.6, 0.05))
    motion = build_motion(
        body,
        cls=WithSupport,
        support_vertices=torch.from_numpy(np.asarray(box.vertices, dtype=np.float32)),
        support_faces=torch.from_numpy(np.asarray(box.faces, dtype=np.int64)),
        support_normals=torch.tensor([[0.0, 0.3, 0.95]]),
        support_height=torch.tensor([0.75]),
    )
    m = random_mirror(8)
    mm = mirror_motion(motion, m)
    assert type(mm) is WithSupport and mm.support_kind == "table"
    assert torch.allclose(mm.support_vertices, m.points(motion.support_vertices))
    assert torch.equal(mm.support_faces, rewind_faces(motion.support_faces))
    assert torch.allclose(mm.support_normals, m.vectors(motion.support_normals))
    assert torch.equal(mm.support_height, motion.support_height)
    assert trimesh.Trimesh(mm.support_vertices.numpy(), mm.support_faces.numpy(), process=False).volume > 0
    assert_same(mirror_motion(mm, m), motion)


def test_mirror_motion_refuses_smplx_and_a_second_plane(body):
    motion = build_motion(body)
    smplx = dataclasses.replace(motion, body_model="smplx", body_params={"betas": torch.zeros(2, 10)})
    with pytest.raises(ValueError, match="SMPL-X is fitted after mirroring"):
        mirror_motion(smplx, random_mirror(0))
    once = mirror_motion(motion, random_mirror(0))
    with pytest.raises(ValueError, match="another plane"):
        mirror_motion(once, random_mirror(1))


def test_marker_only_motion_mirrors_without_a_body(body):
    motion = dataclasses.replace(build_motion(body), body_model=None, body_params={})
    m = random_mirror(9)
    mm = mirror_motion(motion, m)
    assert mm.body_params == {} and mm.body_model is None
    assert_same(mirror_motion(mm, m), motion)


def test_mirrored_pelvis_rotation_matches_the_matrix_formula(body):
    """R' = M R S for the root, checked on the Euler angles mirror_procedural_params writes."""
    params = random_params(body, 2, 3, seed=4)
    m = random_mirror(11)
    mirrored = mirror_procedural_params(params, m)
    r = euler_to_matrix(params["angles"][..., 0, :])
    r_m = euler_to_matrix(mirrored["angles"][..., 0, :])
    assert (r_m - m.matrix @ r @ S).abs().max() <= 1e-12


def test_a_mesh_support_is_read_through_the_mirror():
    import trimesh

    from graspgen.geometry.support import BoxSupport, MeshSupport
    from graspgen.pipeline.mirror import ReflectedSupport, mirror_support

    m = SagittalMirror(torch.tensor([0.3, -0.2, 0.9]), torch.tensor([0.6, 0.8]))
    box = BoxSupport((1.0, 0.5), size=(1.2, 0.6), height=0.8, yaw=0.4)
    mesh = MeshSupport.from_trimesh(trimesh.Trimesh(box.vertices.numpy(), box.faces.numpy()))
    reflected = mirror_support(mesh, m)
    assert isinstance(reflected, ReflectedSupport) and mirror_support(reflected, m) is mesh
    as_box = mirror_support(box, m)  # a box stays a box: computed another way
    points = torch.rand(500, 3, dtype=torch.float64) * torch.tensor([4.0, 4.0, 1.6]) - torch.tensor([1.0, 1.5, 0.0])
    near = as_box.signed_distance(points).abs() < 0.02  # the mesh's grid is exact near the surface
    torch.testing.assert_close(
        reflected.signed_distance(points)[near], as_box.signed_distance(points)[near], atol=6e-3, rtol=0
    )
    xy = points[:, :2]
    assert torch.equal(torch.isfinite(reflected.top_height(xy)), torch.isfinite(as_box.top_height(xy)))
    area = lambda p: 0.5 * float((p[:, 0] * p.roll(-1, 0)[:, 1] - p.roll(-1, 0)[:, 0] * p[:, 1]).sum())  # noqa: E731
    assert area(reflected.footprint()) == pytest.approx(1.2 * 0.6, rel=1e-6)  # still counter-clockwise
