"""Pure geometry: rotations, frames, interpolation, surface sampling and signed distances.

The lowest layer of graspgen: it imports nothing else from the package.
"""

from graspgen.geometry.frames import (
    FloorTransform,
    approach_frame,
    body_frame,
    canonicalize_motion,
    forward_direction,
    from_pelvis_tokens,
    object_frame,
    to_pelvis_tokens,
)
from graspgen.geometry.grid_sdf import GridSDF
from graspgen.geometry.interpolation import fill_masked_frames, linear_interpolation
from graspgen.geometry.mesh import as_trimesh, sample_surface, signed_distance
from graspgen.geometry.rotations import (
    axis_angle_to_matrix,
    euler_to_matrix,
    matrix_to_axis_angle,
    matrix_to_euler,
    matrix_to_quaternion,
    matrix_to_rot6d,
    rot6d_to_matrix,
    rotation_about_z,
)
from graspgen.geometry.sampling import farthest_point_sample, random_point_sample
from graspgen.geometry.sdf import MeshSDF

__all__ = [
    "FloorTransform",
    "GridSDF",
    "MeshSDF",
    "as_trimesh",
    "axis_angle_to_matrix",
    "canonicalize_motion",
    "forward_direction",
    "from_pelvis_tokens",
    "linear_interpolation",
    "fill_masked_frames",
    "farthest_point_sample",
    "random_point_sample",
    "matrix_to_axis_angle",
    "matrix_to_rot6d",
    "approach_frame",
    "body_frame",
    "object_frame",
    "rot6d_to_matrix",
    "rotation_about_z",
    "euler_to_matrix",
    "matrix_to_euler",
    "matrix_to_quaternion",
    "sample_surface",
    "signed_distance",
    "to_pelvis_tokens",
]
