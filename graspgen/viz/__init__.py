"""Pictures and videos of bodies, objects and motions (a small numpy rasteriser, headless), and an
interactive browser viewer of motion files (:mod:`graspgen.viz.viewer`, on viser)."""

from graspgen.viz.render import (
    Camera,
    hand_camera,
    render_frame,
    render_grasps,
    render_grid,
    render_motion_strip,
    render_motion_video,
    render_pose,
    scene_camera,
)
from graspgen.viz.viewer import MotionViewer, clip_motion, serve_motion, write_viewer_html

__all__ = [
    "Camera",
    "hand_camera",
    "render_frame",
    "render_grasps",
    "render_grid",
    "render_motion_strip",
    "render_motion_video",
    "render_pose",
    "scene_camera",
    "MotionViewer",
    "clip_motion",
    "serve_motion",
    "write_viewer_html",
]
