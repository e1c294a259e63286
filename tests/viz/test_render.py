"""The renderer draws what a person needs to judge a grasp: checked on pixels, not file sizes."""

import imageio.v2 as imageio
import numpy as np
import pytest
import torch
import trimesh

import graspgen.viz.render as render_module
from graspgen.body.markers import load_marker_set
from graspgen.viz import (
    Camera,
    hand_camera,
    render_frame,
    render_grasps,
    render_grid,
    render_motion_strip,
    render_motion_video,
    render_pose,
)

# A body standing at the origin, facing +y (right hip at +x), 1.7 m tall: the left arm hangs,
# the right hand reaches forward to the side of a 25 × 25 × 30 cm box on a 0.8 m table.
_JOINTS = np.array([
    [0.00, 0.00, 0.95],  # pelvis
    [-0.10, 0.00, 0.88], [0.10, 0.00, 0.88],  # hips
    [0.00, 0.00, 1.06],  # spine1
    [-0.10, 0.01, 0.49], [0.10, 0.01, 0.49],  # knees
    [0.00, 0.00, 1.18],  # spine2
    [-0.10, 0.00, 0.08], [0.10, 0.00, 0.08],  # ankles
    [0.00, 0.00, 1.25],  # spine3
    [-0.11, 0.13, 0.03], [0.11, 0.13, 0.03],  # feet
    [0.00, -0.01, 1.47],  # neck
    [-0.07, 0.00, 1.40], [0.07, 0.00, 1.40],  # collars
    [0.00, 0.03, 1.56],  # head
    [-0.18, 0.00, 1.41], [0.18, 0.00, 1.41],  # shoulders
    [-0.21, 0.00, 1.14], [0.20, 0.20, 1.22],  # elbows
    [-0.22, 0.03, 0.90], [0.22, 0.40, 1.05],  # wrists
])  # fmt: skip


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def _markers(joints: np.ndarray) -> np.ndarray:
    """143 markers: hands laid out from the wrists along the forearms, feet on the heel and toe
    markers, every other marker at some joint (inside the body)."""
    ms = load_marker_set("f15_p22")
    m = np.array([joints[i % 22] for i in range(len(ms))], dtype=np.float64)
    # (side, wrist, elbow, direction the palm faces)
    for side, w, e, palm_dir in (("R", 21, 19, [1.0, 0.0, 0.0]), ("L", 20, 18, [1.0, 0.0, 0.0])):
        wrist = joints[w]
        a = _unit(joints[w] - joints[e])
        p = _unit(np.asarray(palm_dir) - np.dot(palm_dir, a) * a)
        s = np.cross(a, p)
        for f, code in enumerate(("IDX", "MID", "RNG", "PNK")):
            for k in (1, 2, 3):
                m[ms.index(f"{side}{code}{k}")] = wrist + a * (0.085 + 0.024 * k) + s * (0.027 - 0.018 * f)
        for k in (1, 2, 3, 4):
            m[ms.index(f"{side}THM{k}")] = wrist + a * (0.03 + 0.022 * k) + s * (0.04 + 0.008 * k) + p * 0.01 * k
        palm = ms.groups["right_palm" if side == "R" else "left_palm"].tolist()
        for n, i in enumerate(palm):
            m[i] = wrist + a * (0.02 + 0.013 * (n // 4)) + s * (0.027 - 0.017 * (n % 4)) + p * 0.012
        m[ms.index(f"{side}IHAND")] = wrist + a * 0.06 + s * 0.025 - p * 0.015
        m[ms.index(f"{side}OHAND")] = wrist + a * 0.06 - s * 0.025 - p * 0.015
        m[ms.index(f"{side}IWR")] = wrist + s * 0.025
        m[ms.index(f"{side}OWR")] = wrist - s * 0.025
    for side, ankle, foot in (("L", joints[7], joints[10]), ("R", joints[8], joints[11])):
        m[ms.index(f"{side}HEL")] = ankle + [0.0, -0.06, -0.06]
        m[ms.index(f"{side}TOE")] = foot + [0.0, 0.06, 0.0]
    return m


_MARKERS = _markers(_JOINTS)
# The box's -x face touches the right palm (palm markers at x ≈ 0.235).
_BOX = trimesh.creation.box(extents=(0.25, 0.25, 0.30))
_BOX_VERTS = np.asarray(_BOX.vertices) + [0.245 + 0.125, 0.50, 0.95]
_BOX_FACES = np.asarray(_BOX.faces)


def _body_pixels(img: np.ndarray) -> np.ndarray:
    c = img.astype(np.float64) / 255
    return (c[..., 2] - c[..., 0] > 0.15) & (c[..., 2] > 0.2)


def _object_pixels(img: np.ndarray) -> np.ndarray:
    c = img.astype(np.float64) / 255
    return (c[..., 0] - c[..., 2] > 0.25) & (c[..., 0] >= c[..., 1]) & (c[..., 1] > 0.15)


def _red_pixels(img: np.ndarray) -> np.ndarray:
    c = img.astype(np.float64) / 255
    return (c[..., 0] > 0.45) & (c[..., 1] < 0.2) & (c[..., 2] < 0.2)


def _no_temp_files(folder) -> bool:
    return not [p for p in folder.rglob("*") if p.name.startswith(".")]


def test_frame_shows_body_and_object():
    img = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, size=(200, 240))
    assert img.shape == (240, 200, 3) and img.dtype == np.uint8
    assert _body_pixels(img).mean() > 0.05
    assert _object_pixels(img).mean() > 0.01
    # Torch tensors work as well as numpy arrays.
    same = render_frame(torch.from_numpy(_JOINTS), torch.from_numpy(_MARKERS), torch.from_numpy(_BOX_VERTS),
                        torch.from_numpy(_BOX_FACES), size=(200, 240))  # fmt: skip
    assert np.abs(same.astype(int) - img.astype(int)).max() <= 2


def test_object_behind_the_body_is_hidden():
    camera = Camera(eye=(0.0, 4.0, 1.1), target=(0.0, 0.0, 1.0))  # in front of the body, looking at it
    small = trimesh.creation.box(extents=(0.2, 0.2, 0.3))
    beside = np.asarray(small.vertices) + [0.8, -0.4, 1.05]
    behind = np.asarray(small.vertices) + [0.0, -0.4, 1.05]
    seen = _object_pixels(render_frame(_JOINTS, _MARKERS, beside, small.faces, camera=camera, size=(160, 160))).sum()
    hidden = _object_pixels(render_frame(_JOINTS, _MARKERS, behind, small.faces, camera=camera, size=(160, 160))).sum()
    assert seen > 100
    assert hidden < 0.2 * seen
    # And the body hides the floor grid: the object alone leaves the floor visible there.
    alone = render_frame(None, None, behind, small.faces, camera=camera, size=(160, 160))
    assert _body_pixels(alone).sum() == 0


def test_contact_probabilities_colour_the_hand():
    camera = hand_camera(_MARKERS, _JOINTS, _BOX_VERTS, size=(160, 160), object_faces=_BOX_FACES)
    zero = render_frame(
        _JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, marker_contact=np.zeros(143), camera=camera, size=(160, 160)
    )
    hot = np.zeros(143)
    hot[load_marker_set("f15_p22").right_hand.numpy()] = 1.0
    one = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, marker_contact=hot, camera=camera, size=(160, 160))
    plain = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, camera=camera, size=(160, 160))
    assert _red_pixels(one).sum() > 50
    assert _red_pixels(zero).sum() < 0.1 * _red_pixels(one).sum()
    assert np.abs(one.astype(int) - zero.astype(int)).sum() > 0
    assert _body_pixels(plain).sum() > 200  # the close-up shows the hand


def test_nothing_to_draw_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        render_frame()
    with pytest.raises(ValueError, match="at least one"):
        render_pose(tmp_path / "x.png")
    with pytest.raises(ValueError, match="at least one"):
        render_grid(tmp_path / "g.png", [{"title": "empty"}])
    assert not list(tmp_path.iterdir())


def test_markers_only_and_point_clouds(tmp_path):
    points = trimesh.sample.sample_surface(_BOX, 800, seed=0)[0] + _BOX_VERTS.mean(0)
    p = render_grid(tmp_path / "grid.png", [
        {"markers": _MARKERS, "object_points": points, "title": "markers + points"},
        {"joints": _JOINTS, "object_vertices": _BOX_VERTS, "object_faces": _BOX_FACES, "title": "joints + mesh"},
    ], columns=2, size=(160, 180))  # fmt: skip
    image = imageio.imread(p)[..., :3]
    left, right = image[:, : image.shape[1] // 2], image[:, image.shape[1] // 2 :]
    for half in (left, right):
        assert _body_pixels(half).mean() > 0.002
        assert _object_pixels(half).mean() > 0.01
    pose = imageio.imread(render_pose(tmp_path / "pose.png", _JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, title="t",
                                      size=(160, 160)))  # fmt: skip
    assert pose.shape[0] > 160 and pose.shape[1] == 160  # the title bar sits above the picture
    assert _no_temp_files(tmp_path)


def _walk(t: int) -> tuple[np.ndarray, np.ndarray]:
    """The standing body sliding 0.6 m along +y towards the box, raising its right hand."""
    joints = np.repeat(_JOINTS[None], t, 0).copy()
    markers = np.repeat(_MARKERS[None], t, 0).copy()
    shift = np.linspace(-0.6, 0.0, t)
    joints[:, :, 1] += shift[:, None]
    markers[:, :, 1] += shift[:, None]
    return joints, markers


def test_motion_strip_and_video(tmp_path):
    joints, markers = _walk(12)
    contact = np.zeros(143)
    contact[load_marker_set("f15_p22").right_hand.numpy()] = 1.0
    strip = imageio.imread(render_motion_strip(tmp_path / "strip.png", joints, markers, _BOX_VERTS, _BOX_FACES,
                                               num_panels=3, title="walk", marker_contact=contact,
                                               size=(160, 160)))  # fmt: skip
    assert strip.shape[1] > 2 * strip.shape[0]
    assert _object_pixels(strip).mean() > 0.002 and _body_pixels(strip).mean() > 0.02
    video = render_motion_video(tmp_path / "motion.mp4", joints, markers, _BOX_VERTS, _BOX_FACES, fps=10, size=160,
                                progress=False)  # fmt: skip
    frames = imageio.mimread(video)
    assert len(frames) == len(joints)
    assert frames[0].shape[:2] == (160, 160)
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1  # the body moved
    assert _object_pixels(frames[-1]).mean() > 0.005
    gif = render_motion_video(tmp_path / "motion.gif", joints[:3], markers[:3], _BOX_VERTS, _BOX_FACES, size=96,
                              progress=False)  # fmt: skip
    assert len(imageio.mimread(gif)) == 3
    assert _no_temp_files(tmp_path)


def test_frame_counter_is_drawn():
    plain = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, size=(160, 160))
    label = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, size=(160, 160), frame_label="frame 12/61")
    corner = (slice(0, 20), slice(0, 80))
    assert np.abs(label[corner].astype(int) - plain[corner].astype(int)).sum() > 1000
    assert np.array_equal(label[40:], plain[40:])


def test_grasp_sheet_has_full_views_and_close_ups(tmp_path):
    k = 2
    markers = np.repeat(_MARKERS[None], k, 0)
    joints = np.repeat(_JOINTS[None], k, 0)
    contact = np.zeros((k, 143))
    contact[1, load_marker_set("f15_p22").right_hand.numpy()] = 1.0
    path = render_grasps(tmp_path / "grasps.png", torch.from_numpy(markers), joints, contact, _BOX_VERTS, _BOX_FACES,
                         titles=["a", "b"], columns=2, size=(120, 140))  # fmt: skip
    sheet = imageio.imread(path)[..., :3]
    assert sheet.shape[1] > 4 * 120 and sheet.shape[0] > 140
    # Four views side by side (full, close-up, full, close-up): each shows body and object.
    views = np.array_split(sheet[-140:], 4, axis=1)
    for view in views:
        assert _body_pixels(view).mean() > 0.01
        assert _object_pixels(view).mean() > 0.005
    assert _red_pixels(views[3]).sum() > _red_pixels(views[1]).sum() + 20  # sample b's contacts
    with pytest.raises(ValueError):
        render_grasps(tmp_path / "none.png", np.zeros((0, 143, 3)))
    assert _no_temp_files(tmp_path)


def test_failed_render_leaves_no_file(tmp_path, monkeypatch):
    joints, markers = _walk(4)
    calls = {"n": 0}
    real = render_module._Stage.render

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("boom")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(render_module._Stage, "render", failing)
    with pytest.raises(RuntimeError, match="boom"):
        render_motion_video(tmp_path / "motion.mp4", joints, markers, size=96, progress=False)
    assert not list(tmp_path.iterdir())


def test_a_fitted_body_surface_is_drawn_instead_of_the_capsules():
    from graspgen.body.procedural import ProceduralBody

    body = ProceduralBody()
    out = body.forward_angles(body.neutral_angles(1), return_vertices=True)
    verts, faces = out.vertices[0].numpy(), body.faces.numpy()
    img = render_frame(
        out.joints[0], out.markers[0], _BOX_VERTS, _BOX_FACES, size=(200, 240), body_vertices=verts, body_faces=faces
    )
    capsules = render_frame(out.joints[0], out.markers[0], _BOX_VERTS, _BOX_FACES, size=(200, 240))
    assert _body_pixels(img).mean() > 0.03 and _object_pixels(img).mean() > 0.01
    assert np.abs(img.astype(int) - capsules.astype(int)).max() > 50  # another surface, not the capsules
    # the surface alone is enough to draw (no joints, no markers)
    alone = render_frame(None, None, None, None, size=(120, 160), body_vertices=verts, body_faces=faces)
    assert _body_pixels(alone).mean() > 0.03
