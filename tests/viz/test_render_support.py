"""The support under the object (a table, a shelf) in the pictures: drawn where it stands, in its
own colour, shadowed, framed without pulling the view off the person; and passed through by
``graspgen render``'s helpers. Checked on pixels, small images."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from graspgen.geometry.paths import convex_hull as convex_hull_2d
from graspgen.geometry.support import BoxSupport, auto_table
from graspgen.pipeline.motion import GraspMotion
from graspgen.viz import (
    render_frame,
    render_grasps,
    render_grid,
    render_motion_strip,
    render_motion_video,
    render_pose,
    scene_camera,
)
from tests.viz.test_render import _BOX_FACES, _BOX_VERTS, _JOINTS, _MARKERS, _object_pixels

SIZE = (96, 96)
# The 0.8 m table under the test scene's box (its bottom at z = 0.8), long side facing the body.
TABLE = auto_table(_BOX_VERTS, _JOINTS[0, :2])
SUPPORT = {"support_vertices": TABLE.vertices, "support_faces": TABLE.faces}


def _table_pixels(img: np.ndarray) -> np.ndarray:
    """Greyish-wood pixels: warmer than the floor and the sky, darker than the floor, not orange."""
    c = img.astype(np.float64) / 255
    warm = c[..., 0] - c[..., 2]
    return (warm > 0.04) & (warm < 0.2) & (c.mean(-1) < 0.72) & (c[..., 1] < c[..., 0])


def _silhouette(camera, points: np.ndarray, size=SIZE, shrink: float = 0.85) -> np.ndarray:
    """``(H, W)`` mask of the convex hull of ``points (N, 3)`` on the image, shrunk about its centre
    (so that the mask is well inside the outline)."""
    w, h = size
    x, y, _ = camera.project(points, w, h)
    hull = convex_hull_2d(np.stack([x, y], 1))
    hull = hull.mean(0) + shrink * (hull - hull.mean(0))
    px, py = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    inside = np.ones((h, w), bool)
    for a, b in zip(hull, np.roll(hull, -1, 0)):
        # Counter-clockwise in (x, y) with y down means clockwise on screen: keep one side consistently.
        cross = (b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])
        inside &= cross >= 0
    return inside


def test_the_table_is_drawn_where_it_stands_and_only_with_a_support():
    camera = scene_camera(_JOINTS, _MARKERS, _BOX_VERTS, size=SIZE, **SUPPORT)
    with_table = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, camera=camera, size=SIZE, **SUPPORT)
    without = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, camera=camera, size=SIZE)
    region = _silhouette(camera, TABLE.vertices.numpy().astype(np.float64))
    assert region.mean() > 0.1  # the table fills a good part of the view
    # Where the table stands: table-coloured with it, not without (floor, sky, body, box there).
    assert _table_pixels(with_table)[region].mean() > 0.5
    assert _table_pixels(without)[region].mean() < 0.02
    assert np.abs(with_table.astype(int) - without.astype(int))[region].sum(-1).mean() > 40
    # Far from it (the top rows above the head), the pictures are the same.
    assert np.array_equal(with_table[:8], without[:8])
    # The object on the table keeps its colour: the table's is distinct from it.
    assert _object_pixels(with_table).sum() > 20 and not (_object_pixels(with_table) & _table_pixels(with_table)).any()


def test_a_table_top_casts_a_shadow_on_the_floor_under_it():
    # A slab (a table top without legs) 0.8 m up: the floor under it is visible and shadowed.
    slab = BoxSupport(TABLE.centre_xy, TABLE.size, TABLE.height, TABLE.yaw, thickness=0.04)
    camera = scene_camera(_JOINTS, _MARKERS, _BOX_VERTS, size=SIZE, **SUPPORT)
    with_slab = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, camera=camera, size=SIZE,
                             support_vertices=slab.vertices, support_faces=slab.faces)  # fmt: skip
    without = render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, camera=camera, size=SIZE)
    floor = np.concatenate([TABLE.footprint().numpy(), np.zeros((4, 1))], 1)
    under = _silhouette(camera, floor, shrink=0.7)
    same_kind = under & (np.abs(with_slab.astype(int) - without.astype(int)).max(-1) < 60)  # floor in both
    same_kind &= ~_table_pixels(with_slab)
    assert same_kind.sum() > 20
    darker = without[same_kind].astype(int).sum(-1) - with_slab[same_kind].astype(int).sum(-1)
    assert darker.mean() > 30, darker.mean()


def test_framing_includes_the_table_but_stays_on_body_and_object():
    plain = scene_camera(_JOINTS, _MARKERS, _BOX_VERTS, size=SIZE)
    framed = scene_camera(_JOINTS, _MARKERS, _BOX_VERTS, size=SIZE, **SUPPORT)
    x, y, z = framed.project(TABLE.vertices.numpy().astype(np.float64), *SIZE)
    assert (z > 0).all() and (x >= 0).all() and (x <= SIZE[0]).all() and (y >= 0).all() and (y <= SIZE[1]).all()
    assert np.linalg.norm(np.subtract(framed.target, plain.target)) < 0.5
    # A huge support (a 20 m platform) is framed only near the person: the view stays close.
    huge = BoxSupport(TABLE.centre_xy, (20.0, 20.0), TABLE.height, TABLE.yaw)
    far = scene_camera(_JOINTS, _MARKERS, _BOX_VERTS, size=SIZE, support_vertices=huge.vertices,
                       support_faces=huge.faces)  # fmt: skip

    def distance(camera):
        return np.linalg.norm(np.subtract(camera.eye, camera.target))

    assert distance(far) < 1.6 * distance(framed)
    assert np.linalg.norm(np.subtract(far.target, plain.target)) < 0.8


def test_every_renderer_takes_the_support(tmp_path):
    from PIL import Image

    def table_share(path) -> float:
        return float(_table_pixels(np.asarray(Image.open(path).convert("RGB"))).mean())

    t = 3
    joints, markers = np.repeat(_JOINTS[None], t, 0), np.repeat(_MARKERS[None], t, 0)
    strip = render_motion_strip(tmp_path / "strip.png", joints, markers, _BOX_VERTS, _BOX_FACES, num_panels=2,
                                size=SIZE, **SUPPORT)  # fmt: skip
    plain = render_motion_strip(tmp_path / "plain.png", joints, markers, _BOX_VERTS, _BOX_FACES, num_panels=2,
                                size=SIZE)  # fmt: skip
    assert table_share(strip) > 0.1 and table_share(plain) < 0.01
    video = render_motion_video(tmp_path / "m.gif", joints, markers, _BOX_VERTS, _BOX_FACES, size=SIZE[0],
                                progress=False, **SUPPORT)  # fmt: skip
    import imageio.v2 as imageio

    frames = imageio.mimread(video)
    assert len(frames) == t and _table_pixels(np.asarray(frames[0])[..., :3]).mean() > 0.1
    pose = render_pose(tmp_path / "pose.png", _JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, size=SIZE, **SUPPORT)
    assert table_share(pose) > 0.1
    grid = render_grid(tmp_path / "grid.png", [dict(joints=_JOINTS, markers=_MARKERS, object_vertices=_BOX_VERTS,
                                                    object_faces=_BOX_FACES, **SUPPORT)], size=SIZE)  # fmt: skip
    assert table_share(grid) > 0.05
    sheet = render_grasps(tmp_path / "grasps.png", _MARKERS[None], _JOINTS[None], None, _BOX_VERTS, _BOX_FACES,
                          size=SIZE, **SUPPORT)  # fmt: skip
    assert table_share(sheet) > 0.05


def test_half_a_support_is_an_error():
    with pytest.raises(ValueError, match="support_vertices and support_faces go together"):
        render_frame(_JOINTS, _MARKERS, _BOX_VERTS, _BOX_FACES, size=SIZE, support_vertices=TABLE.vertices)
    with pytest.raises(ValueError, match=r"support_vertices must have shape \(V, 3\)"):
        render_frame(_JOINTS, _MARKERS, size=SIZE, support_vertices=np.zeros((8, 2)), support_faces=TABLE.faces)


def test_graspgen_render_helpers_pass_the_motion_support(tmp_path):
    from PIL import Image

    from graspgen.cli.render import _object_kwargs, render_strip

    t = 3
    joints = torch.from_numpy(np.repeat(_JOINTS[None, None], t, 1)).float()
    markers = torch.from_numpy(np.repeat(_MARKERS[None, None], t, 1)).float()
    motion = GraspMotion(
        markers=markers, joints=joints, grasp_markers=markers[:, -1], grasp_joints=joints[:, -1],
        marker_contact=torch.zeros(1, 143), object_contact=torch.zeros(1, 8), object_points=torch.zeros(8, 3),
        start_joints=joints[0, 0], object_vertices=torch.from_numpy(_BOX_VERTS).float(),
        object_faces=torch.from_numpy(_BOX_FACES), **SUPPORT,
    )  # fmt: skip
    back = GraspMotion.load(motion.save(tmp_path / "m.npz"))
    kwargs = _object_kwargs(back)
    assert torch.equal(kwargs["support_faces"], TABLE.faces)
    torch.testing.assert_close(kwargs["support_vertices"], TABLE.vertices)
    assert "support_vertices" not in _object_kwargs(GraspMotion(**{**motion.__dict__, "support_vertices": None}))
    path = render_strip(tmp_path / "strip.png", back, 0, num_panels=1)
    assert _table_pixels(np.asarray(Image.open(path).convert("RGB"))).mean() > 0.05
