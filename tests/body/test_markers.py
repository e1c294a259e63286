import json
from importlib import resources

import pytest
import torch

from graspgen.body import BODY_PARTS, load_marker_set


def r(a, b):
    return list(range(a, b + 1))


@pytest.fixture(scope="module")
def f15():
    return load_marker_set("f15_p22")


def test_f15_p22_group_ranges(f15):
    assert len(f15) == 143 and len(f15.names) == len(set(f15.names)) == 143
    expected = {
        "body": r(0, 37),
        "foot": r(38, 43),
        "head": r(44, 48),
        "finger": r(49, 78),
        "left_fingers": r(49, 63),
        "right_fingers": r(64, 78),
        "hand": r(79, 84),
        "face": r(85, 94),
        "eyelids": r(95, 98),
        "palm": r(99, 142),
        "left_palm": r(99, 120),
        "right_palm": r(121, 142),
        "right_hand": r(64, 78) + r(121, 142),
        "left_hand": r(49, 63) + r(99, 120),
        "heels": [9, 25],
        "toes": [40, 43],
        "fingers": r(49, 78),
    }
    for group, indices in expected.items():
        assert f15.groups[group].tolist() == indices, group
    assert len(f15.right_hand) == 37
    assert f15.index("LHEL") == 9 and f15.index("RHEL") == 25
    assert f15.index("LTOE") == 40 and f15.index("RTOE") == 43
    assert f15.heels.tolist() == [9, 25] and f15.toes.tolist() == [40, 43]
    assert set(f15.feet.tolist()) == {9, 25, *r(38, 43)}


def test_f15_vertex_ids_follow_the_json_file_order(f15):
    raw = json.loads(resources.files("graspgen.body").joinpath("data/smplx_markerset.json").read_text())
    ids = [v for g in raw["markersets"] if g["type"] != "palm_5" for v in g["indices"].values()]
    assert f15.vertex_ids.tolist() == ids
    assert f15.vertex_ids.dtype == torch.long
    assert f15.vertex_ids[f15.index("RIDX3")] == 7667


def test_f0_p5_has_no_fingers_and_five_palm_markers_per_hand():
    m = load_marker_set("f0_p5")
    assert len(m) == 79
    assert len(m.fingers) == 0
    assert m.groups["palm_5"].tolist() == r(69, 78)
    assert m.right_hand.tolist() == r(74, 78)
    assert m.heels.tolist() == [9, 25]


def test_part_ids_cover_nine_parts_and_split_hands(f15):
    assert f15.part_ids.shape == (143,)
    assert sorted(f15.part_ids.unique().tolist()) == list(range(len(BODY_PARTS))) and len(BODY_PARTS) == 9
    assert {BODY_PARTS[i] for i in f15.part_ids[f15.right_hand].tolist()} == {"right_fingers", "right_palm"}
    assert BODY_PARTS[f15.part_ids[f15.index("RIHAND")]] == "right_palm"
    assert BODY_PARTS[f15.part_ids[f15.index("LTHM1")]] == "left_palm"


def test_unknown_names_raise(f15):
    with pytest.raises(KeyError, match="known"):
        load_marker_set("f99")
    with pytest.raises(KeyError, match="XYZ"):
        f15.index("XYZ")


def test_marker_body_frame_matches_the_joint_frame_of_a_posed_body():
    """Waist centre at the origin and facing +y, like canonicalize_motion on the joints: a body
    turned by any yaw and moved on the floor comes back to the same canonical markers."""
    import math

    from graspgen.body.markers import marker_body_frame
    from graspgen.body.procedural import ProceduralBody
    from graspgen.geometry import FloorTransform, canonicalize_motion

    out = ProceduralBody()(torch.tensor([[0.0, 0.0, 0.4]]), torch.zeros(1, 63))
    markers, joints = out.markers, out.joints[:, :22]
    frame = marker_body_frame(markers)
    canonical = frame.apply(markers)
    waist = [load_marker_set().index(n) for n in ("LFWT", "LBWT", "RFWT", "RBWT", "MFWT", "MBWT")]
    torch.testing.assert_close(canonical[:, waist, :2].mean(dim=1), torch.zeros(1, 2), atol=1e-5, rtol=0)
    joint_frame = canonicalize_motion(joints[:, None])[1]
    assert abs(float(frame.yaw - joint_frame.yaw)) < math.radians(3)  # the same heading as the hips'
    moved = FloorTransform.from_yaw_translation(torch.tensor([2.1]), torch.tensor([[0.7, -1.3, 0.0]])).invert(markers)
    torch.testing.assert_close(marker_body_frame(moved).apply(moved), canonical, atol=1e-5, rtol=0)
    with pytest.raises(ValueError, match=r"\(B, 143, 3\)"):
        marker_body_frame(markers[:, :100])
