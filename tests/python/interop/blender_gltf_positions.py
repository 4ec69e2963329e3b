"""Run inside Blender: ``blender -b --factory-startup -P blender_gltf_positions.py --
IN.glb FRAME_TIME FRAMES OUT.json``.

Imports IN (.glb or .gltf) with Blender's own glTF importer (io_scene_gltf2,
default options: glTF's +Y up to Blender's +Z up, a Blender unit per metre,
the skin's joints as the bones of an armature) and writes every bone head's
world position at the times k * FRAME_TIME, k = 0 .. FRAMES - 1, as JSON:
``{"names": [J], "heads": [FRAMES][J][3]}``. The importer puts t seconds on
frame t * fps (the scene's whole frames per second, here the nearest to
1 / FRAME_TIME), so a frame time like 0.0333333 lands between whole frames:
each time is evaluated there, at its subframe.
"""

import json
import sys

import bpy

try:  # Blender's glTF importer needs numpy; this script does not (the test checks it is there first)
    import numpy
except ImportError:
    numpy = None
# Blender 3.4's importer writes np.bool, an alias numpy 1.24 (Debian 12's)
# removed; it meant the builtin bool, which the alias always was.
if numpy is not None and "bool" not in vars(numpy):
    numpy.bool = bool

argv = sys.argv[sys.argv.index("--") + 1:]
src, frame_time, frames, dst = argv[0], float(argv[1]), int(argv[2]), argv[3]
fps = max(1, round(1 / frame_time))
for obj in list(bpy.data.objects):
    bpy.data.objects.remove(obj, do_unlink=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = fps, 1.0
result = bpy.ops.import_scene.gltf(filepath=src)
if result != {"FINISHED"}:
    raise SystemExit(f"the glTF import did not finish: {result}")
arm = next(o for o in scene.objects if o.type == "ARMATURE")
names = [b.name for b in arm.pose.bones]
heads = []
for k in range(frames):
    frame = k * frame_time * fps
    scene.frame_set(int(frame), subframe=frame - int(frame))
    heads.append([list(arm.matrix_world @ arm.pose.bones[n].head) for n in names])
with open(dst, "w") as f:
    json.dump({"names": names, "heads": heads}, f)
