"""Imports a BVH with Blender's own importer and writes what Blender made of
it as JSON, for check.py to compare with skeleton.csv.

Run inside Blender (one run per file: Blender's start and the import are
the slow part):

    blender --background --factory-startup --python-exit-code 1 \
        --python blender_check.py -- FUSED.bvh OUT.json EVERY

The import uses the settings a user picks for skelfuse's BVH (centimetres,
y up): Scale 0.01 (Blender works in metres), the default axes (Forward -Z,
Up Y, which turn the file's y up into Blender's z up), Update Scene FPS and
Update Scene Duration on. Then, for every EVERY-th BVH frame (Blender frame
frame_start + k), each bone's head and tail in world space, metres.
"""

import builtins
import json
import math
import sys
import time

import bpy
from io_anim_bvh import import_bvh

argv = sys.argv[sys.argv.index("--") + 1 :]
bvh_path, out_path, every = argv[0], argv[1], int(argv[2])

settings = dict(
    filepath=bvh_path,
    target="ARMATURE",
    global_scale=0.01,
    frame_start=1,
    use_fps_scale=False,
    update_scene_fps=True,
    update_scene_duration=True,
    axis_forward="-Z",
    axis_up="Y",
)
start = time.time()
stock_error = None
try:
    bpy.ops.import_anim.bvh(**settings)
except RuntimeError as e:
    # The 3.4 importer opens the file with mode 'rU', which Python 3.11
    # refuses; Debian's Blender runs its add-ons on the system's 3.11,
    # blender.org's 3.4 on its bundled 3.10, where 'rU' is 'r'. Only that
    # failure is retried, with 'rU' read as 3.10 reads it; check.py says so.
    if "invalid mode: 'rU'" not in str(e):
        raise
    stock_error = next(l for l in str(e).splitlines() if "invalid mode" in l).strip()
    import_bvh.open = lambda file, mode="r", *a, **k: builtins.open(file, mode.replace("U", ""), *a, **k)
    bpy.ops.import_anim.bvh(**settings)
imported = time.time() - start

scene = bpy.context.scene
arm = next(o for o in scene.objects if o.type == "ARMATURE")
action = arm.animation_data.action
keys = [len(c.keyframe_points) for c in action.fcurves]
first, last = (int(round(v)) for v in action.frame_range)

def gimbal_margin_deg(pb):
    """How far the pose bone's Euler middle angle is from ±90°, degrees.

    The importer stores each bone's rotation as Euler angles of the file's
    order in the bone's own basis, in 32-bit floats, and keeps them
    continuous from frame to frame (its outer two angles wind up to
    thousands of degrees); at that middle angle's ±90° the outer two
    become one, and a single float's rounding there moves the bone's tail.
    """
    mode = pb.rotation_mode
    if len(mode) != 3:
        return 90.0
    middle = pb.rotation_euler["XYZ".index(mode[1])]
    return 90.0 - abs(math.degrees(math.asin(math.sin(middle))))


samples = {}
start = time.time()
for k in range(0, last - first + 1, every):
    scene.frame_set(first + k)
    world = arm.matrix_world
    samples[k] = {
        pb.name: [list(world @ pb.head), list(world @ pb.tail), gimbal_margin_deg(pb)]
        for pb in arm.pose.bones
    }
sampled = time.time() - start

result = {
    "blender": bpy.app.version_string,
    "python": sys.version.split()[0],
    "stock_import_error": stock_error,
    "fps": scene.render.fps,
    "fps_base": scene.render.fps_base,
    "scene_frames": [scene.frame_start, scene.frame_end],
    "action_frames": [first, last],
    "keyframes_per_curve": [min(keys), max(keys)],
    "curves": len(keys),
    # Bone -> its parent, as the importer built the armature from the file.
    "bones": {b.name: (b.parent.name if b.parent else None) for b in arm.data.bones},
    "children": {b.name: len(b.children) for b in arm.data.bones},
    "every": every,
    "samples": samples,
    "seconds": {"import": imported, "sample": sampled},
}
with open(out_path, "w") as f:
    json.dump(result, f)
