"""Run inside Blender: ``blender -b --factory-startup -P blender_bvh_positions.py -- IN.bvh OUT.json``.

Imports IN.bvh with Blender's own BVH importer (io_anim_bvh, default options:
Y-up file to Blender's Z-up world, scale 1, one Blender frame per BVH frame
starting at frame 1) and writes every bone head's world position per frame,
and the bone tails of leaf bones (the End Sites), as JSON:
``{"names": [J], "heads": [T][J][3], "tails": {name: [T][3]}}``.
"""

import builtins
import json
import sys

import bpy
from io_anim_bvh import import_bvh


def _open_without_universal_newlines(file, mode="r", *args, **kwargs):
    # Blender 3.4's importer opens files with mode 'rU', which Python 3.11
    # removed; plain 'r' reads the same text (universal newlines are the default).
    return builtins.open(file, mode.replace("U", ""), *args, **kwargs)


import_bvh.open = _open_without_universal_newlines  # the importer's module only; not Python's

argv = sys.argv[sys.argv.index("--") + 1:]
src, dst = argv[0], argv[1]
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj, do_unlink=True)
result = bpy.ops.import_anim.bvh(filepath=src, update_scene_fps=False, update_scene_duration=True)
if result != {"FINISHED"}:
    raise SystemExit(f"the BVH import did not finish: {result}")
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
names = [b.name for b in arm.pose.bones]
leaves = [b.name for b in arm.pose.bones if not b.children]
heads, tails = [], {n: [] for n in leaves}
first, last = (int(round(f)) for f in arm.animation_data.action.frame_range)
for frame in range(first, last + 1):
    scene.frame_set(frame)
    heads.append([list(arm.matrix_world @ arm.pose.bones[n].head) for n in names])
    for n in leaves:
        tails[n].append(list(arm.matrix_world @ arm.pose.bones[n].tail))
with open(dst, "w") as f:
    json.dump({"names": names, "heads": heads, "tails": tails, "first_frame": first}, f)
