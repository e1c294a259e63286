"""Run inside Blender: import a .glb and a .bvh and print every frame's joint positions as JSON.

    blender -b --factory-startup --python tests/blender/import_animation.py -- MOTION.glb MOTION.bvh OUT.json

Both go through Blender's own importers with their default axes (glTF: y-up converted to z-up;
BVH: Forward -Z, Up Y), so the positions are in Blender's z-up world. OUT.json:
``{"glb"|"bvh": {"frame_range": [first, last], "objects": [...], "frames": {frame: {bone: [x, y, z]}}}}``.
"""

import builtins
import json
import sys

import bpy
import numpy

# Blender 3.4 (Debian 12) against its own Python 3.11 and numpy 1.24: the glTF importer still
# uses numpy.bool and the BVH importer open(..., "rU"), both since removed.
if not hasattr(numpy, "bool"):
    numpy.bool = bool
_open = builtins.open
builtins.open = lambda file, mode="r", *a, **k: _open(file, mode.replace("U", ""), *a, **k)

glb, bvh, out = sys.argv[sys.argv.index("--") + 1 :]
result = {}
for kind, path in (("glb", glb), ("bvh", bvh)):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = 30
    if kind == "glb":
        bpy.ops.import_scene.gltf(filepath=path)
    else:
        bpy.ops.import_anim.bvh(filepath=path, axis_forward="-Z", axis_up="Y", global_scale=1.0, use_fps_scale=False)
    (armature,) = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    first, last = (int(f) for f in armature.animation_data.action.frame_range)
    frames = {}
    for f in range(first, last + 1):
        scene.frame_set(f)
        frames[f] = {b.name: list(armature.matrix_world @ b.head) for b in armature.pose.bones}
    result[kind] = {"frame_range": [first, last], "objects": [o.name for o in bpy.data.objects], "frames": frames}
with _open(out, "w") as f:
    json.dump(result, f)
