"""Pictures and videos of bodies, objects and motions (a small numpy rasteriser, headless)."""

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
]
