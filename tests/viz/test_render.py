import imageio.v2 as imageio
import numpy as np
import pytest
import trimesh

from graspgen.viz import render_grid, render_motion_strip, render_motion_video, render_pose


@pytest.fixture
def motion():
    rng = np.random.default_rng(0)
    joints = rng.normal(size=(8, 22, 3)) * 0.2 + np.array([0, 0, 1.0])
    joints[:, :, 1] += np.linspace(0, 1, 8)[:, None]
    markers = rng.normal(size=(8, 143, 3)) * 0.2 + np.array([0, 0, 1.0])
    return joints, markers


def test_render_pose_and_grid_write_pngs(tmp_path, motion):
    joints, markers = motion
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.2))
    p = render_pose(tmp_path / "a" / "pose.png", joints[0], markers[0], box.vertices, box.faces, title="t")
    image = imageio.imread(p)
    assert image.ndim == 3 and image.shape[0] > 100
    assert image[..., :3].std() > 5  # something was drawn
    g = render_grid(tmp_path / "grid.png", [{"markers": markers[i], "object_points": box.vertices} for i in range(4)], columns=2)
    assert imageio.imread(g).shape[1] > image.shape[1]
    assert not list(tmp_path.rglob(".*.png"))  # no temp files left


def test_motion_strip_and_video(tmp_path, motion):
    joints, markers = motion
    strip = imageio.imread(render_motion_strip(tmp_path / "strip.png", joints, markers, num_panels=4))
    assert strip.shape[1] > 2 * strip.shape[0]
    video = render_motion_video(tmp_path / "motion.mp4", joints, markers, fps=10, size=2, progress=False)
    frames = imageio.mimread(video)
    assert len(frames) == len(joints)
    assert not np.array_equal(frames[0], frames[-1])  # the body moved


def test_nothing_to_draw_is_an_error(tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        render_pose(tmp_path / "x.png")
