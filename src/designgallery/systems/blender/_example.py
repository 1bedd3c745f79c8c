"""The example ``.blend`` files, made from Blender's own primitives (no binary in the repo).

:func:`example_blend` writes (once, into a cache folder) a small still life: a floor and a
back wall, a faceted ball under a subdivision modifier with a Principled material, a box,
a torus, a key area light, a fill point light, a grey world and a camera. The demos
``blender`` and ``blender-lights`` and the tests use it; ``examples/blender_scene.py``
writes it where a user asks.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["example_blend", "write_example", "EXAMPLE_PARAMETERS"]

#: the demo's parameter list (also in src/designgallery/demos/blender.toml)
EXAMPLE_PARAMETERS = [
    {"path": 'objects["Key"].data.energy', "low": 50.0, "high": 1500.0, "log": True, "name": "key power"},
    {"path": 'objects["Key"].location[0]', "low": -4.0, "high": 4.0, "name": "key x"},
    {"path": 'objects["Key"].data.type', "choices": ["AREA", "SPOT", "POINT"], "name": "key type"},
    {"path": 'materials["Ball"].node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value',
     "low": 0.0, "high": 1.0, "name": "ball roughness"},
    {"path": 'materials["Ball"].node_tree.nodes["Principled BSDF"].inputs["Metallic"].default_value',
     "low": 0.0, "high": 1.0, "name": "ball metallic"},
    {"path": 'objects["Ball"].modifiers["Subdivision"].render_levels', "type": "integer", "low": 0, "high": 3,
     "name": "ball subdivisions"},
    {"path": 'worlds["World"].node_tree.nodes["Background"].inputs["Strength"].default_value',
     "low": 0.02, "high": 1.5, "log": True, "name": "world strength"},
    {"path": 'cameras["Camera"].lens', "low": 24.0, "high": 70.0, "name": "focal length"},
]


def _material(bpy, name, rgb, roughness=0.5, metallic=0.0):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*rgb, 1.0)
    b.inputs["Roughness"].default_value = roughness
    b.inputs["Metallic"].default_value = metallic
    return m


def _aim(obj, target):
    from mathutils import Vector
    d = Vector(target) - obj.location
    obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def write_example(path) -> Path:
    """Build the example scene in this process's Blender and save it to ``path``."""
    from ._bpy import bpy_module, quiet
    bpy = bpy_module()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with quiet():
        bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.name = "Scene"

    def link(name, data, loc=(0, 0, 0), coll=None):
        ob = bpy.data.objects.new(name, data)
        (coll or sc.collection).objects.link(ob)
        ob.location = loc
        return ob

    room = bpy.data.collections.new("Room")
    props = bpy.data.collections.new("Props")
    sc.collection.children.link(room)
    sc.collection.children.link(props)
    import bmesh

    def mesh(name, build, loc, mat, coll):
        me = bpy.data.meshes.new(name)
        bm = bmesh.new()
        build(bm)
        bm.to_mesh(me)
        bm.free()
        me.materials.append(mat)
        return link(name, me, loc, coll)

    grey = _material(bpy, "Room", (0.6, 0.6, 0.58), 0.8)
    # the floor stops at the wall: a light hooked behind it would light nothing the camera sees
    mesh("Floor", lambda bm: bmesh.ops.create_grid(bm, x_segments=1, y_segments=1, size=5.0), (0, -2.0, 0), grey, room)
    wall = mesh("Wall", lambda bm: bmesh.ops.create_grid(bm, x_segments=1, y_segments=1, size=5.0), (0, 3.0, 2.5),
                grey, room)
    wall.rotation_euler = (1.5707963, 0, 0)
    ball = mesh("Ball", lambda bm: bmesh.ops.create_icosphere(bm, subdivisions=1, radius=0.9),
                (0, 0.4, 0.9), _material(bpy, "Ball", (0.8, 0.25, 0.1), 0.3), props)
    sub = ball.modifiers.new("Subdivision", "SUBSURF")
    sub.levels = sub.render_levels = 2
    for f in ball.data.polygons:
        f.use_smooth = True
    mesh("Box", lambda bm: bmesh.ops.create_cube(bm, size=1.0), (1.9, 1.0, 0.5),
         _material(bpy, "Box", (0.15, 0.35, 0.75), 0.5), props)
    with quiet():
        bpy.ops.mesh.primitive_torus_add(location=(-1.9, 0.6, 0.25), major_radius=0.6, minor_radius=0.25)
    torus = bpy.context.object
    torus.name = "Torus"
    for c in torus.users_collection:
        c.objects.unlink(torus)
    props.objects.link(torus)
    torus.data.materials.append(_material(bpy, "Torus", (0.9, 0.75, 0.2), 0.25, 0.8))

    key = bpy.data.lights.new("Key", "AREA")
    key.energy, key.size = 300.0, 1.0
    _aim(link("Key", key, (2.5, -2.5, 4.0)), (0, 0.4, 0.5))
    fill = bpy.data.lights.new("Fill", "POINT")
    fill.energy, fill.shadow_soft_size = 60.0, 0.3
    link("Fill", fill, (-3.0, -1.5, 2.5))

    world = bpy.data.worlds.new("World")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.5, 0.55, 0.6, 1.0)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.15
    sc.world = world
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 35.0
    co = link("Camera", cam, (0, -7.5, 2.6))
    _aim(co, (0, 0.5, 0.9))
    sc.camera = co
    sc.render.resolution_x, sc.render.resolution_y = 640, 500
    sc.render.engine = "CYCLES"
    with quiet():
        bpy.ops.wm.save_as_mainfile(filepath=str(path), compress=False)
    return path


def _cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "designgallery" / "blender"


def example_blend() -> Path:
    """The example file, written once per version of this module (its name carries a hash
    of this source, so an edited generator makes a new file, never a stale one)."""
    digest = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:12]
    path = _cache() / f"example-{digest}.blend"
    if not path.is_file():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.blend")
        _in_subprocess(tmp)
        os.replace(tmp, path)
    return path


def _in_subprocess(path: Path) -> None:
    """Write the example in a fresh interpreter: ``read_factory_settings`` would otherwise
    discard a file this process has open for a running session."""
    import subprocess
    import sys
    code = ("import sys; from designgallery.systems.blender._example import write_example; "
            "write_example(sys.argv[1])")
    r = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True)
    if r.returncode != 0 or not path.is_file():
        raise RuntimeError(f"writing the example .blend failed: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
