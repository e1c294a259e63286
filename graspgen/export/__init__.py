"""Export fitted bodies: AMASS-layout SMPL-X ``.npz`` files, per-frame ``.ply`` meshes and a
``.glb`` scene of the grasp frame (docs/bodies.md: opening them in Blender)."""

from graspgen.export.amass import amass_arrays, save_amass_npz
from graspgen.export.meshes import write_frame_meshes, write_mesh, write_scene_glb

__all__ = ["amass_arrays", "save_amass_npz", "write_frame_meshes", "write_mesh", "write_scene_glb"]
