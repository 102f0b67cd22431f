"""Import a .glb into Blender (bpy) and print what arrived, as JSON.

Run with a Python that has ``bpy`` (it needs numpy<2, so it lives in its own
venv): ``python tests/tools/blender_import.py anim.glb``. Prints
``{"shape_keys": [...], "keyframes": {name: [first, last, count]}, "fps": n}``.
"""

import json
import sys

import bpy


def fcurves_of(action):
    """F-curves of an action, for Blender 5 (layers/strips/channelbags) and older."""
    curves = list(getattr(action, "fcurves", []) or [])
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in getattr(strip, "channelbags", []):
                curves.extend(bag.fcurves)
    return curves


def main(path: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    out = {"meshes": len(meshes), "shape_keys": [], "keyframes": {},
           "fps": bpy.context.scene.render.fps}
    for obj in meshes:
        keys = obj.data.shape_keys
        if keys is None:
            continue
        out["vertices"] = len(obj.data.vertices)
        out["shape_keys"] = [k.name for k in keys.key_blocks]
        action = keys.animation_data.action if keys.animation_data else None
        if action is None:
            continue
        for fc in fcurves_of(action):
            name = fc.data_path.split('"')[1] if '"' in fc.data_path else fc.data_path
            frames = [p.co[0] for p in fc.keyframe_points]
            if frames:
                out["keyframes"][name] = [min(frames), max(frames), len(frames)]
    print("RESULT " + json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[-1])
