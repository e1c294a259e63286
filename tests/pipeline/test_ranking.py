"""The grasp ranking's physical score (:func:`graspgen.pipeline.placement.grasp_scores`) on
hand-built scenes whose order is known by construction.

The scene: the procedural body standing with its right arm reaching forward, and a vertical pole
(radius 3 cm, its side sampled on a regular 2 mm × 2.6 mm grid) placed so that the fingertip that
reaches farthest touches it at a grid point. The pole lies beyond the plane through that fingertip,
so no marker is inside it, and the exact distance of a marker to it is ``ρ − r`` (``ρ`` its
horizontal distance to the pole's axis): the reference the terms are checked against. Each test
moves the body, a marker or a joint by a known amount and checks that exactly the term concerned
changes by that amount, that the score orders the grasps accordingly, and that the term's scale
in :class:`RankingWeights` does what its docstring says (``Σ term / scale``).
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import pytest
import torch

from graspgen.body.markers import load_marker_set
from graspgen.body.procedural import ProceduralBody
from graspgen.metrics.plausibility import BodyReference, non_hand_markers
from graspgen.pipeline.placement import RankingWeights, grasp_scores

RADIUS = 0.03
STEP = 0.002  # the pole's sampling along its axis; vertical moves are multiples of it
ANGLES = 72
BAND = 0.25  # the pole spans the fingertip's height ± 25 cm
TERMS = tuple(f.name for f in fields(RankingWeights) if not f.name.startswith("support"))  # no support here
MS = load_marker_set()
FORWARD = torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
UP = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)


class Scene:
    def __init__(self) -> None:
        body = ProceduralBody().double()
        angles = body.neutral_angles(1)
        angles[:, body.joint_index("right_shoulder")] = torch.tensor([0.0, 0.3, 1.3], dtype=torch.float64)
        angles[:, body.joint_index("right_elbow")] = torch.tensor([0.0, 0.0, 0.3], dtype=torch.float64)
        out = body.forward_angles(angles)
        self.joints, self.markers = out.joints[0], out.markers[0]
        self.tip = int((self.markers @ FORWARD).argmax())  # the marker that reaches farthest forward
        assert self.tip in MS.right_hand.tolist()
        tip = self.markers[self.tip]
        self.axis = tip[:2] + RADIUS * FORWARD[:2]  # the pole's axis, (x, y)
        theta = -math.pi / 2 + 2 * math.pi * torch.arange(ANGLES, dtype=torch.float64) / ANGLES  # 0: the tip
        levels = tip[2] + STEP * torch.arange(-round(BAND / STEP), round(BAND / STEP) + 1, dtype=torch.float64)
        self.theta, self.levels = theta, levels
        radial = torch.stack([theta.cos(), theta.sin(), torch.zeros_like(theta)], -1)  # (A, 3)
        ring = torch.cat([self.axis, torch.zeros(1, dtype=torch.float64)]) + RADIUS * radial
        self.points = (ring[None] + levels[:, None, None] * UP).reshape(-1, 3)
        self.normals = radial.expand(len(levels), -1, -1).reshape(-1, 3)
        self.reference = BodyReference.from_pose(self.joints, self.markers)

    def exact_distance(self, markers: torch.Tensor) -> torch.Tensor:
        """``(..., N)`` the signed distance to the continuous pole (inside the band)."""
        return (markers[..., :2] - self.axis).norm(dim=-1) - RADIUS

    def inside_point(self, depth: float, angle_index: int, level_index: int) -> torch.Tensor:
        """A point ``depth`` inside the pole, on the radial line of one grid point."""
        t = self.theta[angle_index]
        xy = self.axis + (RADIUS - depth) * torch.stack([t.cos(), t.sin()])
        return torch.cat([xy, self.levels[level_index : level_index + 1]])

    def score(self, markers, joints=None, weights: RankingWeights | None = None) -> dict[str, torch.Tensor]:
        """Terms of a stack of grasps ``(M, 143, 3)`` (joints: the scene's unless given)."""
        if joints is None:
            joints = self.joints.expand(len(markers), -1, -1)
        return grasp_scores(markers, joints, self.points, self.normals, self.reference, weights)


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene()


def only(**scales: float) -> RankingWeights:
    """Weights that ignore every term (infinite scale) but the given ones."""
    return RankingWeights(**{name: scales.get(name, math.inf) for name in TERMS})


def moved(markers: torch.Tensor, offset) -> torch.Tensor:
    return markers + torch.as_tensor(offset, dtype=torch.float64)


def assert_other_terms_equal(terms, row: int, base_row: int, changed: set[str], atol: float = 1e-12):
    for name in TERMS:
        if name not in changed:
            torch.testing.assert_close(terms[name][row], terms[name][base_row], atol=atol, rtol=0, msg=name)


def test_the_clean_grasp_costs_only_its_hand_gap(scene):
    terms = scene.score(scene.markers[None])
    hand = scene.exact_distance(scene.markers[MS.right_hand]).abs()
    assert hand.min() < 1e-12  # the fingertip touches the pole
    torch.testing.assert_close(terms["hand_gap"][0], hand.topk(3, largest=False).values.mean(), atol=1.5e-3, rtol=0)
    assert terms["hand_gap"][0] < 0.01
    for name in ("penetration", "hand_depth", "body_inside", "foot_gap", "below_floor", "proportions"):
        torch.testing.assert_close(terms[name][0], torch.zeros((), dtype=torch.float64), atol=1e-12, rtol=0)
    torch.testing.assert_close(terms["score"], terms["hand_gap"] / RankingWeights().hand_gap, atol=1e-12, rtol=0)


def test_a_hand_farther_from_the_object_scores_worse(scene):
    away = [0.0, 0.01, 0.03, 0.06]  # the whole body stepped back (horizontally) this far
    markers = torch.stack([moved(scene.markers, -d * FORWARD) for d in away])
    terms = scene.score(markers)
    exact = scene.exact_distance(markers[:, MS.right_hand]).abs().topk(3, dim=1, largest=False).values.mean(dim=1)
    torch.testing.assert_close(terms["hand_gap"], exact, atol=1.5e-3, rtol=0)
    assert terms["hand_gap"][2] > terms["hand_gap"][0] + 0.025  # 3 cm back: about 3 cm more
    for row in range(1, 4):
        assert_other_terms_equal(terms, row, 0, {"hand_gap"})
    assert (terms["score"].diff() > 0).all()  # best first, in the order of the distance
    ignored = scene.score(markers, weights=replace(RankingWeights(), hand_gap=math.inf))["score"]
    torch.testing.assert_close(ignored, ignored[:1].expand(4), atol=1e-12, rtol=0)  # indifferent to the gap


def test_a_hand_inside_the_object_costs_its_depth_and_penetration(scene):
    depths = [0.0, 0.01, 0.02]  # the whole body stepped forward, the fingertip this deep in the pole
    markers = torch.stack([moved(scene.markers, d * FORWARD) for d in depths])
    terms = scene.score(markers)
    exact = scene.exact_distance(markers)
    # the fingertip, on the radial line of a grid point, is the deepest marker
    torch.testing.assert_close(terms["hand_depth"], torch.tensor(depths, dtype=torch.float64), atol=1e-9, rtol=0)
    torch.testing.assert_close(terms["penetration"], (-exact).clamp_min(0).sum(dim=1), atol=2e-3, rtol=0)
    assert (exact[1] < 0).sum() == 1 and (exact[2] < 0).sum() > 1  # 1 cm: the fingertip alone; 2 cm: more
    torch.testing.assert_close(terms["penetration"][1], terms["hand_depth"][1], atol=1e-9, rtol=0)
    assert terms["penetration"][2] > terms["hand_depth"][2] + 0.005  # the sum over all markers inside
    torch.testing.assert_close(terms["body_inside"], torch.zeros(3, dtype=torch.float64))  # hand markers only
    for row in range(1, 3):
        assert_other_terms_equal(terms, row, 0, {"hand_gap", "penetration", "hand_depth"})
    assert (terms["score"].diff() > 0).all()
    # with only the depth counted, 1 cm in costs 1 cm / scale more than touching
    depth_only = scene.score(markers, weights=only(hand_depth=0.005))["score"]
    torch.testing.assert_close(depth_only, torch.tensor(depths, dtype=torch.float64) / 0.005, atol=1e-6, rtol=0)
    ignored = scene.score(markers, weights=replace(RankingWeights(), hand_depth=math.inf, penetration=math.inf))
    torch.testing.assert_close(ignored["score"], ignored["hand_gap"] / RankingWeights().hand_gap, atol=1e-12, rtol=0)


def test_a_body_marker_counts_inside_the_object_past_5_mm(scene):
    k = int(torch.nonzero(non_hand_markers())[0])  # a marker that is not on a hand
    assert scene.exact_distance(scene.markers[k]) > 0.05
    depths = [0.0, 0.004, 0.006, 0.02]
    rows = []
    for depth in depths:
        m = scene.markers.clone()
        if depth:
            m[k] = scene.inside_point(depth, ANGLES // 2, 10)  # the far side of the pole, 20 cm under the hand
        rows.append(m)
    terms = scene.score(torch.stack(rows))
    torch.testing.assert_close(terms["body_inside"], torch.tensor([0.0, 0.0, 1.0, 1.0], dtype=torch.float64))
    torch.testing.assert_close(terms["penetration"], torch.tensor(depths, dtype=torch.float64), atol=1e-9, rtol=0)
    for row in range(1, 4):
        assert_other_terms_equal(terms, row, 0, {"penetration", "body_inside"})
    assert (terms["score"].diff() > 0).all()
    w = RankingWeights()
    torch.testing.assert_close(
        terms["score"] - terms["score"][0],
        torch.tensor([0.0, 0.004 / w.penetration, 0.006 / w.penetration + 1, 0.02 / w.penetration + 1]).double(),
        atol=1e-6,
        rtol=0,
    )
    # counted, not measured: 6 mm and 2 cm inside are the same one marker
    counted = scene.score(torch.stack(rows), weights=only(body_inside=1.0))["score"]
    torch.testing.assert_close(counted, torch.tensor([0.0, 0.0, 1.0, 1.0], dtype=torch.float64), atol=1e-12, rtol=0)


def test_feet_off_the_floor_and_markers_under_it(scene):
    z = scene.markers[:, 2]
    offsets = [0.0, 0.05, -0.03, 0.03, -0.10, 0.02]  # the whole body raised (sunk) this far
    markers = torch.stack([moved(scene.markers, dz * UP) for dz in offsets])
    terms = scene.score(markers)
    gaps = torch.tensor([abs(dz) for dz in offsets], dtype=torch.float64)
    torch.testing.assert_close(terms["foot_gap"], gaps, atol=1e-12, rtol=0)  # floating and sinking alike
    under = int((z < 0.09).sum())  # 10 cm down: every marker lower than 9 cm goes below z = −1 cm
    assert under >= len(MS.feet)
    torch.testing.assert_close(terms["below_floor"], torch.tensor([0, 0, 0, 0, under, 0], dtype=torch.float64))
    for row in range(1, len(offsets)):  # the hand moves along the (uniformly sampled) pole
        assert_other_terms_equal(terms, row, 0, {"foot_gap", "below_floor"}, atol=1e-9)
    s = terms["score"]
    assert s[0] < s[3] < s[1] < s[4]
    torch.testing.assert_close(s[3], s[2], atol=1e-9, rtol=0)
    torch.testing.assert_close(s[5] - s[0], torch.tensor(1.0, dtype=torch.float64), atol=1e-9, rtol=0)  # 2 cm: 1
    ignored = scene.score(markers, weights=replace(RankingWeights(), foot_gap=math.inf, below_floor=math.inf))
    torch.testing.assert_close(ignored["score"], ignored["score"][:1].expand(6), atol=1e-9, rtol=0)


def test_below_floor_counts_markers_under_1_cm_whatever_the_feet(scene):
    feet = set(MS.feet.tolist())
    k = min((i for i in range(len(MS)) if i not in feet), key=lambda i: float(scene.markers[i, 2]))  # not a foot
    rows = []
    for height in (None, -0.009, -0.011, -0.5):
        m = scene.markers.clone()
        if height is not None:
            m[k, 2] = height
        rows.append(m)
    terms = scene.score(torch.stack(rows))
    torch.testing.assert_close(terms["below_floor"], torch.tensor([0.0, 0.0, 1.0, 1.0], dtype=torch.float64))
    for row in range(1, 4):
        assert_other_terms_equal(terms, row, 0, {"below_floor"})  # the feet still stand on the floor
    assert terms["score"][0] == terms["score"][1] < terms["score"][2] == terms["score"][3]


def _bone_moved(joints: torch.Tensor, parent: int, child: int, by: float) -> torch.Tensor:
    """``joints`` with the (leaf) joint ``child`` moved ``by`` metres along its bone."""
    out = joints.clone()
    bone = joints[child] - joints[parent]
    out[child] = joints[child] + by * bone / bone.norm()
    return out


def test_proportions_are_the_largest_bone_or_shoulder_deviation(scene):
    j = scene.joints
    forearm = float((j[20] - j[18]).norm())  # left elbow → left wrist, a long bone
    neck = float((j[15] - j[12]).norm())  # neck → head, a short one (< 20 cm)
    assert forearm > 0.2 > neck
    pelvis = j[0]
    variants = {
        "forearm +10 %": (_bone_moved(j, 18, 20, 0.10 * forearm), 0.10),
        "forearm −15 %": (_bone_moved(j, 18, 20, -0.15 * forearm), 0.15),
        "neck +2 cm": (_bone_moved(j, 12, 15, 0.02), 0.02 / 0.2),  # relative to 20 cm, not to the neck
        "neck +2 cm, forearm +15 %": (_bone_moved(_bone_moved(j, 12, 15, 0.02), 18, 20, 0.15 * forearm), 0.15),
        "grown 20 %": (pelvis + 1.2 * (j - pelvis), 0.20),  # every bone and the shoulders alike
    }
    joints = torch.stack([j] + [v[0] for v in variants.values()])
    markers = scene.markers.expand(len(joints), -1, -1)
    terms = scene.score(markers, joints)
    want = torch.tensor([0.0] + [v[1] for v in variants.values()], dtype=torch.float64)
    torch.testing.assert_close(terms["proportions"], want, atol=1e-9, rtol=0)  # the largest, not the sum
    for row in range(1, len(joints)):
        assert_other_terms_equal(terms, row, 0, {"proportions"}, atol=0)  # the markers are the same
    w = RankingWeights()
    torch.testing.assert_close(terms["score"] - terms["score"][0], want / w.proportions, atol=1e-9, rtol=0)
    ignored = scene.score(markers, joints, replace(w, proportions=math.inf))["score"]
    torch.testing.assert_close(ignored, ignored[:1].expand(len(joints)), atol=0, rtol=0)


def _defects(scene: Scene) -> tuple[torch.Tensor, torch.Tensor]:
    """Six grasps: clean, and one defect each (3 cm away, 1 cm inside, a body marker inside,
    floating 5 cm, a marker under the floor, a forearm 10 % long)."""
    m, j = scene.markers, scene.joints
    inside = m.clone()
    inside[int(torch.nonzero(non_hand_markers())[0])] = scene.inside_point(0.01, ANGLES // 2, 10)
    under = m.clone()
    under[int(torch.nonzero(non_hand_markers())[-1]), 2] = -0.05
    markers = [m, moved(m, -0.03 * FORWARD), moved(m, 0.01 * FORWARD), inside, moved(m, 0.05 * UP), under, m]
    joints = [j] * 6 + [_bone_moved(j, 18, 20, 0.025)]
    return torch.stack(markers), torch.stack(joints)


def test_the_default_weights_rank_the_clean_grasp_first(defects):
    score = defects[2]["score"]
    assert int(score.argmin()) == 0
    assert (score[1:] > score[0] + 0.5).all()  # every defect costs at least half a unit


@pytest.fixture(scope="module")
def defects(scene):
    markers, joints = _defects(scene)
    return markers, joints, scene.score(markers, joints, RankingWeights())


@pytest.mark.parametrize("term", TERMS)
def test_each_scale_divides_its_own_term_only(scene, defects, term):
    """``score = Σ term / scale``: halving a scale doubles that term's share, an infinite one
    drops it, and the terms themselves do not depend on the weights."""
    markers, joints, terms = defects
    base = RankingWeights()
    assert (terms[term] > 0).any()  # some defect shows in this term
    total = sum(terms[name] / getattr(base, name) for name in TERMS)
    torch.testing.assert_close(terms["score"], total, atol=1e-9, rtol=1e-12)
    share = terms[term] / getattr(base, term)
    doubled = scene.score(markers, joints, replace(base, **{term: getattr(base, term) / 2}))
    for name in TERMS:
        torch.testing.assert_close(doubled[name], terms[name], atol=0, rtol=0)
    torch.testing.assert_close(doubled["score"] - terms["score"], share, atol=1e-9, rtol=0)
    dropped = scene.score(markers, joints, replace(base, **{term: math.inf}))["score"]
    torch.testing.assert_close(terms["score"] - dropped, share, atol=1e-9, rtol=0)


@pytest.mark.parametrize("scale", [0.0, -0.01, float("nan")])
def test_a_scale_that_is_not_positive_is_refused(scale):
    """A zero scale once scored a clean grasp nan (0/0) and ranked it last."""
    with pytest.raises(ValueError, match=r"RankingWeights.hand_depth must be a scale > 0"):
        RankingWeights(hand_depth=scale)
    RankingWeights(hand_depth=float("inf"))  # leaves the term out


def test_support_terms_count_markers_in_and_near_the_table(scene):
    from graspgen.geometry.support import BoxSupport

    body = scene.markers.float()
    lowest = float(body[:, 2].min())
    # a table whose top is 5 cm above the lowest marker, under the body: markers under the top are inside
    under = BoxSupport(body[:, :2].mean(0).tolist(), size=(2.0, 2.0), height=lowest + 0.05)
    far = BoxSupport((float(body[:, 0].mean()) + 5.0, 0.0), height=0.8)
    inside = int((body[:, 2] < lowest + 0.05 - 1e-3).sum())
    for support, count in ((under, inside), (far, 0)):
        terms = grasp_scores(body[None], scene.joints[None].float(), scene.points.float(), scene.normals.float(),
                             scene.reference, support_distance=support.signed_distance)  # fmt: skip
        assert int(terms["support_inside"][0]) == count
    assert inside > 0
