"""Export motions and fitted bodies for other programs (docs/bodies.md, "Animation files").

* :func:`write_motion_glb`: glTF 2.0 with the body animated (a skinned mesh, or morph targets of a
  fitted surface), the object and the table; y-up, metres (Blender, three.js, game engines).
* :func:`write_bvh`: the 22-joint skeleton with its offsets and per-frame rotations (Blender,
  MotionBuilder); y-up by default, metres unless ``scale`` says otherwise.
* AMASS-layout SMPL-X ``.npz`` files (:func:`save_amass_npz`), per-frame ``.ply`` meshes and a
  ``.glb`` scene of the grasp frame (docs/bodies.md: opening them in Blender).
"""

from graspgen.export.amass import amass_arrays, amass_arrays_from_params, save_amass_npz
from graspgen.export.bvh import bvh_from_procedural, bvh_from_smplx, bvh_text, write_bvh
from graspgen.export.gltf import motion_glb_bytes, motion_gltf, write_motion_glb
from graspgen.export.meshes import write_frame_meshes, write_mesh, write_scene_glb

__all__ = [
    "amass_arrays",
    "amass_arrays_from_params",
    "save_amass_npz",
    "bvh_from_procedural",
    "bvh_from_smplx",
    "bvh_text",
    "write_bvh",
    "motion_gltf",
    "motion_glb_bytes",
    "write_motion_glb",
    "write_frame_meshes",
    "write_mesh",
    "write_scene_glb",
]
