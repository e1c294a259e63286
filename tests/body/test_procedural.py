"""The procedural body: marker layout, anatomy of marker placement, rigid bones, FK, limits, skin."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from graspgen.body import JOINT_NAMES, JOINT_PARENTS, body_forward, load_marker_set
from graspgen.body.procedural import (
    ALL_JOINT_NAMES,
    ALL_JOINT_PARENTS,
    NUM_ALL_JOINTS,
    ProceduralBody,
    capsule_distance,
)
from graspgen.geometry.rotations import axis_angle_to_matrix, euler_to_matrix, matrix_to_euler


@pytest.fixture(scope="module")
def body() -> ProceduralBody:
    return ProceduralBody()


def _random_angles(body: ProceduralBody, b: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(b, NUM_ALL_JOINTS, 3, generator=g)
    lo, hi = body.angle_limits[..., 0], body.angle_limits[..., 1]
    return lo + (hi - lo) * u


def test_same_marker_layout_and_joints_as_smplx_sets(body):
    ref = load_marker_set("f15_p22")
    assert body.marker_set is ref
    assert body.num_markers == 143
    assert ALL_JOINT_NAMES[:22] == JOINT_NAMES
    assert ALL_JOINT_PARENTS[:22] == JOINT_PARENTS
    assert NUM_ALL_JOINTS == 52
    # 15 finger joints per hand, each finger a chain wrist -> 1 -> 2 -> 3.
    for side, wrist in (("left", 20), ("right", 21)):
        for finger in ("index", "middle", "pinky", "ring", "thumb"):
            j1, j2, j3 = (ALL_JOINT_NAMES.index(f"{side}_{finger}{k}") for k in (1, 2, 3))
            assert (ALL_JOINT_PARENTS[j1], ALL_JOINT_PARENTS[j2], ALL_JOINT_PARENTS[j3]) == (wrist, j1, j2)
    out = body.forward_angles(body.neutral_angles(2))
    assert out.joints.shape == (2, 22, 3) and out.markers.shape == (2, 143, 3)


def test_rest_pose_stands_on_floor_facing_plus_y(body):
    out = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), return_vertices=True)
    assert torch.allclose(body_forward(out.joints)[0], torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)
    assert out.joints[0, 2, 0] > 0 > out.joints[0, 1, 0]  # right hip at +x
    assert abs(float(out.vertices[0, :, 2].min())) < 0.005  # soles on the floor
    height = float(out.vertices[0, :, 2].max())
    assert 1.6 < height < 1.85


def test_named_markers_are_where_their_names_say(body):
    ms = body.marker_set
    out = body.forward_angles(body.neutral_angles(1))
    m, aj = out.markers[0], out.all_joints[0]
    j = body.joint_index

    def mk(name):
        return m[ms.index(name)]

    for side, s in (("L", "left"), ("R", "right")):
        ankle = aj[j(f"{s}_ankle")]
        heel = mk(f"{side}HEL")
        assert heel[1] < ankle[1] - 0.04 and heel[2] < ankle[2] - 0.03  # behind and below the ankle
        assert mk(f"{side}TOE")[1] > aj[j(f"{s}_foot")][1]  # toes ahead of the ball of the foot
        assert abs(mk(f"{side}KNE")[2] - aj[j(f"{s}_knee")][2]) < 0.02
        sign = 1 if side == "R" else -1
        assert sign * (mk(f"{side}KNE")[0] - mk(f"{side}KNI")[0]) > 0.05  # lateral vs medial knee
        # Fingertip markers lie beyond the last finger joint along the finger.
        for code, finger in (("IDX", "index"), ("MID", "middle"), ("RNG", "ring"), ("PNK", "pinky")):
            j2, j3 = aj[j(f"{s}_{finger}2")], aj[j(f"{s}_{finger}3")]
            assert float(torch.dot(mk(f"{side}{code}3") - j3, j3 - j2)) > 0
        j2, j3 = aj[j(f"{s}_thumb2")], aj[j(f"{s}_thumb3")]
        assert float(torch.dot(mk(f"{side}THM4") - j3, j3 - j2)) > 0
    # Every right-hand marker is near the right wrist and closer to it than to the left one.
    rw, lw = aj[j("right_wrist")], aj[j("left_wrist")]
    hand = m[ms.right_hand]
    assert float((hand - rw).norm(dim=-1).max()) < 0.2
    assert bool(((hand - rw).norm(dim=-1) < (hand - lw).norm(dim=-1)).all())
    # Torso and head.
    assert mk("C7")[1] < aj[j("spine3")][1] < mk("CLAV")[1]
    assert mk("STRN")[1] > 0.08 and mk("T10")[1] < -0.08
    assert int(m[:, 2].argmax()) == ms.index("ARIEL")
    assert mk("RFHD")[1] > mk("RBHD")[1]
    # Left markers on the left (−x), right markers on the right.
    for i, name in enumerate(ms.names):
        if name[0] in "LR" and name not in ("LTHM1",) and i < 99:
            assert (m[i, 0] > 0) == (name[0] == "R"), name


def test_left_and_right_markers_mirror_in_rest_pose(body):
    ms = body.marker_set
    m = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3)).markers[0]
    pairs = [
        (i, ms.index("R" + n[1:])) for i, n in enumerate(ms.names) if n.startswith("L") and "R" + n[1:] in ms.names
    ]
    assert len(pairs) > 40
    mirror = torch.tensor([-1.0, 1.0, 1.0])
    for li, ri in pairs:
        torch.testing.assert_close(m[li] * mirror, m[ri], atol=1e-6, rtol=0)
    left, right = ms.groups["left_palm"], ms.groups["right_palm"]
    torch.testing.assert_close(m[left] * mirror, m[right], atol=1e-6, rtol=0)


def test_markers_move_rigidly_with_their_bones(body):
    a = _random_angles(body, 3, seed=1)
    transl = torch.randn(3, 3) * 0.3
    out = body.forward_angles(a, transl)
    bones = body.marker_bones
    for k in range(3):
        local = (out.markers[k] - out.all_joints[k, bones])[:, None, :] @ out.rotations[k, bones]
        torch.testing.assert_close(local[:, 0], body.marker_offsets, atol=1e-5, rtol=0)
    # Distances between markers of one bone do not change with the pose.
    for bone in torch.unique(bones):
        idx = (bones == bone).nonzero()[:, 0]
        if len(idx) > 1:
            d = torch.cdist(out.markers[:, idx], out.markers[:, idx])
            torch.testing.assert_close(d[0], d[1], atol=1e-5, rtol=0)


def test_fk_matches_a_naive_joint_by_joint_reference(body):
    a = _random_angles(body, 2, seed=2)
    transl = torch.tensor([[0.1, -0.2, 0.05], [0.0, 0.3, -0.1]])
    out = body.forward_angles(a, transl)
    rot = euler_to_matrix(a)
    off = body.rest_offsets
    g = [None] * NUM_ALL_JOINTS
    p = [None] * NUM_ALL_JOINTS
    g[0] = rot[:, 0]
    p[0] = transl + torch.tensor([0.0, 0.0, float(body.rest_pelvis_height()[0])])
    for jj in range(1, NUM_ALL_JOINTS):
        par = ALL_JOINT_PARENTS[jj]
        g[jj] = g[par] @ rot[:, jj]
        p[jj] = p[par] + (g[par] @ off[jj])
    torch.testing.assert_close(out.all_joints, torch.stack(p, 1), atol=1e-5, rtol=0)
    torch.testing.assert_close(out.rotations, torch.stack(g, 1), atol=1e-5, rtol=0)


def test_fk_is_differentiable_gradcheck():
    body = ProceduralBody().double()
    a = (torch.rand(1, NUM_ALL_JOINTS, 3, dtype=torch.float64) - 0.5).requires_grad_(True)
    t = torch.zeros(1, 3, dtype=torch.float64, requires_grad=True)
    betas = torch.zeros(1, 4, dtype=torch.float64, requires_grad=True)
    sel = torch.tensor([0, 9, 25, 66, 130])

    def f(a, t, betas):
        return body.forward_angles(a, t, betas).markers[:, sel]

    assert torch.autograd.gradcheck(f, (a, t, betas), eps=1e-6, atol=1e-5)


def test_axis_angle_forward_matches_rotation_forward(body):
    g = torch.Generator().manual_seed(3)
    aa = (torch.rand(2, NUM_ALL_JOINTS, 3, generator=g) - 0.5) * 0.8
    out = body(
        aa[:, 0],
        aa[:, 1:22].reshape(2, 63),
        torch.zeros(2, 3),
        None,
        aa[:, 22:37].reshape(2, 45),
        aa[:, 37:].reshape(2, 45),
    )
    ref = body.forward_rotations(axis_angle_to_matrix(aa))
    torch.testing.assert_close(out.markers, ref.markers)
    with pytest.raises(ValueError, match="body_pose"):
        body(aa[:, 0], torch.zeros(2, 10))
    with pytest.raises(ValueError, match="rotations"):
        body.forward_rotations(torch.eye(3).expand(2, 22, 3, 3))


def test_euler_round_trip_and_limits(body):
    a = _random_angles(body, 4, seed=4)
    a[..., 1] = a[..., 1].clamp(-1.5, 1.5)  # away from gimbal lock
    torch.testing.assert_close(matrix_to_euler(euler_to_matrix(a)), a, atol=1e-4, rtol=0)
    assert bool(body.within_limits(body.clamp_angles(a * 3)).all())
    u = torch.randn(4, NUM_ALL_JOINTS, 3) * 4
    inside = body.angles_from_unconstrained(u)
    assert bool(body.within_limits(inside).all())
    torch.testing.assert_close(
        body.angles_from_unconstrained(body.unconstrained_from_angles(inside, margin=1e-6)), inside, atol=1e-4, rtol=0
    )
    # Knees only bend backwards; left limits mirror the right ones.
    knee = body.joint_index("right_knee")
    assert float(body.angle_limits[knee, 0, 1]) == 0.0 and float(body.angle_limits[knee, 0, 0]) < -2.0
    for name in ("shoulder", "hip", "elbow", "index2", "thumb1"):
        r, left = (
            body.angle_limits[body.joint_index(f"right_{name}")],
            body.angle_limits[body.joint_index(f"left_{name}")],
        )
        torch.testing.assert_close(left[0], r[0])
        torch.testing.assert_close(left[1:], -r[1:].flip(-1))


def test_shape_parameters_change_proportions(body):
    base = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3))
    tall = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), betas=torch.tensor([[1.0, 0.0, 0.0, 0.0]]))
    long_arms = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), betas=torch.tensor([[0.0, 0.0, 1.0, 0.0]]))
    long_legs = body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), betas=torch.tensor([[0.0, 1.0, 0.0, 0.0]]))
    ariel = body.marker_set.index("ARIEL")
    assert float(tall.markers[0, ariel, 2] / base.markers[0, ariel, 2]) == pytest.approx(1.05, abs=0.005)
    assert float(long_arms.joints[0, 21, 0]) > float(base.joints[0, 21, 0]) + 0.015
    assert float(long_legs.joints[0, 0, 2]) > float(base.joints[0, 0, 2]) + 0.02
    # Feet stay on the floor whatever the shape.
    for out in (tall, long_legs):
        heel = body.marker_set.index("LHEL")
        assert abs(float(out.markers[0, heel, 2] - base.markers[0, heel, 2])) < 0.005
    with pytest.raises(ValueError, match="betas"):
        body.forward_angles(torch.zeros(1, NUM_ALL_JOINTS, 3), betas=torch.zeros(1, 10))


def test_capsule_skin_is_closed_and_carries_the_hand_markers(body):
    out = body.forward_angles(_random_angles(body, 1, seed=5), return_vertices=True)
    v, f = out.vertices[0].numpy(), out.faces.numpy()
    per = len(v) // len(body.capsule_radius)
    one = trimesh.Trimesh(v[:per], f[: len(f) // len(body.capsule_radius)], process=False)
    assert one.is_watertight and one.is_winding_consistent and one.volume > 0
    whole = trimesh.Trimesh(v, f, process=False)
    assert whole.is_watertight
    # Palm and finger markers sit on the skin (within a few mm of the capsule surfaces).
    s, e, r = body.capsules(out.all_joints, out.rotations)
    ms = body.marker_set
    d = capsule_distance(out.markers[:, ms.right_hand], s, e, r)
    assert float(d.abs().max()) < 0.004
    # The capsule distance is exact for a single capsule.
    p = torch.tensor([[[0.0, 0.3, 0.0], [0.5, 0.0, 0.0]]])
    dist = capsule_distance(p, torch.zeros(1, 1, 3), torch.tensor([[[1.0, 0.0, 0.0]]]), torch.tensor([[0.1]]))
    torch.testing.assert_close(dist, torch.tensor([[0.2, -0.1]]))


def test_hand_vertices_are_the_hand_skin(body):
    """Each hand's skin vertices are exactly those near that hand's markers: within 4 cm of a
    right-hand marker for the right hand (none farther than the palm), far from the left hand,
    and every right-hand marker has hand skin near it."""
    out = body.forward_angles(_random_angles(body, 1, seed=3), return_vertices=True)
    v = out.vertices[0]
    right, left = body.hand_vertices("right"), body.hand_vertices("left")
    per = len(v) // len(body.capsule_radius)
    assert len(right) == len(left) == 19 * per and not set(right.tolist()) & set(left.tolist())  # palm 4 + 15 phalanges
    ms = body.marker_set
    rm, lm = out.markers[0, ms.right_hand], out.markers[0, ms.left_hand]
    near = torch.cdist(v[right], rm).min(dim=1).values
    assert float(near.max()) < 0.04 and float(torch.cdist(v[right], lm).min()) > 0.05
    assert float(torch.cdist(rm, v[right]).min(dim=1).values.max()) < 0.035  # 82 vertices a capsule: sparse
    # the rest of the skin is not the hand: no other vertex is as close to the right fingertips
    rest = torch.ones(len(v), dtype=torch.bool)
    rest[right] = False
    tips = out.markers[0, [ms.index(n) for n in ms.names if n.startswith("R") and n.endswith("TIP")]]
    if len(tips):
        assert float(torch.cdist(tips, v[rest]).min()) > float(torch.cdist(tips, v[right]).min(dim=1).values.max())
    with pytest.raises(ValueError, match="side"):
        body.hand_vertices("both")


def test_other_marker_sets_share_placements():
    small = ProceduralBody("f0_p5")
    full = ProceduralBody("f15_p22")
    assert small.num_markers == 79
    a = _random_angles(full, 1, seed=7)
    ms, mf = small.forward_angles(a).markers[0], full.forward_angles(a).markers[0]
    for i, name in enumerate(small.marker_set.names):
        if name in full.marker_set.names:
            torch.testing.assert_close(ms[i], mf[full.marker_set.index(name)])
    with pytest.raises(KeyError, match="marker set"):
        ProceduralBody("no_such_set")


def test_batch_independence(body):
    a = _random_angles(body, 3, seed=6)
    together = body.forward_angles(a).markers
    alone = torch.cat([body.forward_angles(a[i : i + 1]).markers for i in range(3)])
    torch.testing.assert_close(together, alone)
    assert np.isfinite(together.numpy()).all()
