"""Pictures and videos of bodies, objects and motions."""

from graspgen.viz.render import (
    draw_scene,
    render_grid,
    render_motion_strip,
    render_motion_video,
    render_pose,
)

__all__ = ["draw_scene", "render_grid", "render_motion_strip", "render_motion_video", "render_pose"]
