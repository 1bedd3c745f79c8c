"""The blender systems (Blender as a Python module, Cycles on the CPU).

Truth comes from outside the code under test: a second worker process rendering the same
input, a fresh interpreter reopening an exported file, and Cycles itself rendering two
lights together against the palette's sum of the lone renders.
"""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

# not importorskip: a spawned worker imports this module with its parent's sys.path, where
# Blender's script folders (added by importing bpy) shadow the wheel; the system's own
# import (designgallery.systems.blender._bpy) knows to drop them
if importlib.util.find_spec("bpy") is None:
    pytest.skip("bpy is not installed (pip install 'designgallery[blender]')", allow_module_level=True)

import designgallery as dg  # noqa: E402
from designgallery.config import ConfigError  # noqa: E402
from designgallery.evaluation import Evaluator  # noqa: E402



class Images:
    """A mapping that returns a system's whole linear thumbnail render and the worker's pid."""

    def __init__(self, system):
        self.system = system

    def __call__(self, X):
        return np.stack([np.r_[self.system.image(x).ravel(), os.getpid()] for x in X])


def _small(**kw):
    return dg.system("blender", thumbnail=[32, 24], samples=8, **kw)


@pytest.mark.slow
def test_the_same_input_renders_the_same_image_in_two_worker_processes():
    s = _small()
    A, B = s.space.sample(2, np.random.default_rng(3))
    with Evaluator(Images(s), executor="processes", workers=1) as e1:
        a1 = e1(A[None])[0]
    with Evaluator(Images(s), executor="processes", workers=1) as e2:
        b2, a2 = e2(np.stack([B, A]))            # A after another input: nothing of B may leak
    assert a1[-1] != a2[-1] and a1[-1] != os.getpid()        # two different spawned workers
    assert np.array_equal(a1[:-1], a2[:-1])
    assert np.abs(b2[:-1] - a1[:-1]).max() > 0.05            # and the inputs do change the picture


def test_bad_parameters_are_named_before_anything_renders(tmp_path):
    cases = [
        ({"path": 'objects["Lamp"].data.energy', "low": 1, "high": 2}, "'Lamp'"),
        ({"path": 'objects["Key"].data.nonsense', "low": 1, "high": 2}, "'nonsense'"),
        ({"path": 'materials["Ball"].node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value',
          "low": -1.0, "high": 1.0}, "outside Blender's range"),
        ({"path": 'objects["Key"].data.type', "choices": ["AREA", "LASER"]}, "'LASER'"),
        ({"path": 'objects["Key"].location', "low": 0, "high": 1}, "name one element"),
        ({"path": 'objects["Ball"].modifiers["Subdivision"].render_levels', "low": 0, "high": 2}, "integer"),
        ({"path": 'objects["Key"].name', "low": 0, "high": 1}, "not a number"),
    ]
    for spec, words in cases:
        with pytest.raises(ValueError) as e:
            _small(parameters=[spec])
        assert spec["path"] in str(e.value) and words in str(e.value), str(e.value)
    # from a config: one sentence naming the file and the path, and no run folder made
    cfg = tmp_path / "bad.toml"
    cfg.write_text(textwrap.dedent("""
        [system]
        name = "blender"
        blend = "example"
        [[system.parameters]]
        path = 'objects["Lamp"].data.energy'
        low = 1.0
        high = 2.0
    """))
    from designgallery._build import run_config
    with pytest.raises(ConfigError) as e:
        run_config(cfg, out=tmp_path / "g", progress=False)
    assert str(cfg) in str(e.value) and 'objects["Lamp"]' in str(e.value)
    assert not (tmp_path / "g").exists()


def _read_back(blend, paths, snippet=None) -> list:
    """The values at ``paths`` in ``blend`` opened by a fresh interpreter (after running
    ``snippet`` there, if given)."""
    code = textwrap.dedent("""
        import json, sys, bpy
        bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
        if sys.argv[3]:
            exec(open(sys.argv[3]).read(), {})
        print("VALUES=" + json.dumps([bpy.data.path_resolve(p) for p in json.loads(sys.argv[2])]))
    """)
    r = subprocess.run([sys.executable, "-c", code, str(blend), json.dumps(paths), str(snippet or "")],
                       capture_output=True, text=True, timeout=300)
    line = [x for x in r.stdout.splitlines() if x.startswith("VALUES=")]
    assert line, r.stderr[-2000:]
    return json.loads(line[0][7:])


def _same(got, want):
    for g, w in zip(got, want):
        if isinstance(w, float):
            assert g == pytest.approx(w, rel=1e-6, abs=1e-6)
        else:
            assert g == w


def test_an_exported_blend_reopened_holds_the_chosen_values(tmp_path):
    s = _small()
    x = s.space.sample(1, np.random.default_rng(11))[0]
    want = [p.value(v) for p, v in zip(s.params, x)]
    assert want != s.current
    paths = [p.path for p in s.params]
    suffix, data = s.export(x, "blend")
    (tmp_path / f"chosen{suffix}").write_bytes(data)
    _same(_read_back(tmp_path / "chosen.blend", paths), want)
    # the snippet applied to the untouched original gives the same values
    suffix, code = s.export(x, "py")
    (tmp_path / "apply.py").write_bytes(code)
    _same(_read_back(s.blend, paths, tmp_path / "apply.py"), want)
    _same(_read_back(s.blend, paths), s.current)             # and the original was not changed


def test_renders_share_one_scratch_folder_that_is_gone_after_the_process(tmp_path):
    """Three renders in a fresh interpreter whose temporary folder is ``tmp_path``: one
    folder of ours exists while it runs, none once it has exited."""
    code = textwrap.dedent("""
        import os, sys
        import numpy as np
        import designgallery as dg
        s = dg.system("blender", thumbnail=[16, 12], samples=1)
        for x in s.space.sample(3, np.random.default_rng(0)):
            s.image(x)
        print("DURING=" + ",".join(sorted(n for n in os.listdir(sys.argv[1]) if n.startswith("dg-blender-"))))
    """)
    env = dict(os.environ, TMPDIR=str(tmp_path))
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True,
                       timeout=300, env=env)
    line = [x for x in r.stdout.splitlines() if x.startswith("DURING=")]
    assert line, r.stderr[-2000:]
    assert len(line[0][7:].split(",")) == 1 and line[0][7:]
    assert not [n for n in os.listdir(tmp_path) if n.startswith("dg-blender-")]


@pytest.mark.slow
def test_the_palette_sum_of_two_lone_lights_is_cycles_rendering_both(tmp_path):
    """Linear light adds: the palette's composite of two entries' linear media equals
    Cycles rendering both lights at once, up to sampling noise. The tolerance is the noise
    itself: the same two-light render with another seed differs from the first by d0 (mean
    absolute difference); the composite must be within 1.5 d0 of it, while leaving out
    either light is far outside. Images are compared box-filtered 2× (32×25, as the output
    vector sees them)."""
    from designgallery import media
    from designgallery.systems.blender import _lights
    from designgallery.systems.blender._render import box
    L = dg.system("blender-lights", positions=6, full=[64, 50], full_samples=256, exposure=1.0)
    folder = dg.build(L, out=tmp_path / "g", n=4, method="selection", samples=48, batch=16,
                      arrangement={"kind": "hierarchy", "branching": 2, "height": 1}, executor="serial",
                      progress=False)
    doc = json.loads((folder / "gallery.json").read_text())
    # the two brightest entries, so that each one's share of the sum is well above the noise
    byid = {e["id"]: e for e in doc["entries"]}
    bright = sorted(byid, key=lambda k: -media.read_linear(folder / byid[k]["media"]["linear"]["path"], 64, 50).mean())
    a, b = byid[bright[0]], byid[bright[1]]
    lin = [media.read_linear(folder / e["media"]["linear"]["path"], 64, 50) for e in (a, b)]
    xa, xb = (L.space.from_dicts([e["input"]])[0] for e in (a, b))
    bpy = L._session()

    def both(seed):
        ta, tb = int(xa[6]), int(xb[6])
        objs = [bpy.data.objects[f"{_lights.STAGE}-{i}"] for i in range(len(_lights.TYPES))]
        if ta == tb:     # two lights of one type: a copy of the type's object for the second
            extra = objs[ta].copy()
            extra.data = objs[ta].data.copy()
            bpy.data.collections[_lights.STAGE].objects.link(extra)
        else:
            extra = objs[tb]
        for o in objs:
            o.hide_render = True
        _lights.place(bpy, objs[ta], _lights.TYPES[ta], xa, L.diagonal)
        _lights.place(bpy, extra, _lights.TYPES[tb], xb, L.diagonal)
        objs[ta].hide_render = extra.hide_render = False
        from designgallery.systems.blender import _bpy
        img = _bpy.render(bpy, 64, 50, 256, False, seed, 1, L.cycles_settings)
        if extra not in objs:
            bpy.data.objects.remove(extra)
        return img

    together, again = (box(both(seed), 2) for seed in (0, 1))
    lin = [box(x, 2) for x in lin]
    d0 = np.abs(together - again).mean()
    err = np.abs(lin[0] + lin[1] - together).mean()
    print(f"palette: composite vs together {err:.4g}, seed-to-seed noise d0 {d0:.4g}, mean {together.mean():.4g}, "
          f"lone lights {[round(float(np.abs(one - together).mean()), 4) for one in lin]}")
    assert 0 < d0 < 0.05 * together.mean(), (d0, together.mean())   # noise is small next to the picture
    assert err < 1.5 * d0, (err, d0)
    for one in lin:                                           # either light alone is clearly not it
        assert np.abs(one - together).mean() > 3 * d0, (np.abs(one - together).mean(), d0)


@pytest.mark.slow
def test_a_palette_design_exported_as_blend_adds_its_lights(tmp_path):
    """The viewer's lighting.json → a .blend whose 'Design Gallery' collection holds the
    slots' lights at their positions, power × the slot's intensity, colour the slot's."""
    from designgallery.systems.blender import _lights
    L = dg.system("blender-lights", positions=2, exposure=2.0)
    X = L.candidates()[[0, 11]]
    design = {"exposure": 0.5, "lights": [{"vector": X[0].tolist(), "intensity": 1.0, "rgb": [1, 1, 1]},
                                          {"input": L.space.to_dicts(X[1:])[0], "intensity": 0.25,
                                           "rgb": [1.0, 0.5, 0.2]}]}
    suffix, data = L.export_palette(design, "blend")
    (tmp_path / f"lit{suffix}").write_bytes(data)
    names = [f"DG {_lights.TYPES[int(x[6])].name} {i}" for i, x in enumerate(X)]
    paths = [f'objects["{n}"].{a}' for n in names for a in ("location", "data.energy", "data.color")] + \
        ['objects["Key"].hide_render', "scenes[0].view_settings.exposure"]
    code = textwrap.dedent("""
        import json, sys, bpy
        bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
        print("VALUES=" + json.dumps([list(v) if hasattr(v, '__len__') and not isinstance(v, str) else v
                                      for v in (bpy.data.path_resolve(p) for p in json.loads(sys.argv[2]))]))
    """)
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "lit.blend"), json.dumps(paths)],
                       capture_output=True, text=True, timeout=300)
    got = json.loads([x for x in r.stdout.splitlines() if x.startswith("VALUES=")][0][7:])
    base = [_lights.TYPES[int(x[6])].intensity * _lights._BASE_POWER * (L.diagonal / 4) ** 2 for x in X]
    assert np.allclose(got[0], X[0][:3], atol=1e-5) and np.allclose(got[3], X[1][:3], atol=1e-5)
    assert got[1] == pytest.approx(base[0], rel=1e-5) and got[4] == pytest.approx(0.25 * base[1], rel=1e-5)
    assert np.allclose(got[2], [1, 1, 1]) and np.allclose(got[5], [1.0, 0.5, 0.2])
    assert got[6] is False                                   # the scene's own lights are left as they were
    assert got[7] == pytest.approx(np.log2(0.5 * 2.0))


GROW = """
import sys, bpy
from designgallery.systems.blender import write_example
write_example(sys.argv[1])
bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
ng = bpy.data.node_groups.new("Grow", "GeometryNodeTree")
ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
s = ng.interface.new_socket("Scale", in_out="INPUT", socket_type="NodeSocketFloat")
s.default_value, s.min_value, s.max_value = 1.0, 0.1, 3.0
ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
i, o, t = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput"), ng.nodes.new("GeometryNodeTransform")
ng.links.new(i.outputs[0], t.inputs["Geometry"])
ng.links.new(i.outputs[1], t.inputs["Scale"])
ng.links.new(t.outputs[0], o.inputs[0])
m = bpy.data.objects["Box"].modifiers.new("GeometryNodes", "NODES")
m.node_group = ng
print("KEY=" + [k for k in m.keys() if k.startswith("Socket_") and not k.endswith(("_use_attribute", "_attribute_name"))][0])
bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])
"""


def test_a_geometry_nodes_input_is_a_parameter_with_its_sockets_range(tmp_path):
    blend = tmp_path / "grow.blend"
    r = subprocess.run([sys.executable, "-c", GROW, str(blend)], capture_output=True, text=True, timeout=300)
    key = [x for x in r.stdout.splitlines() if x.startswith("KEY=")][0][4:]
    path = f'objects["Box"].modifiers["GeometryNodes"]["{key}"]'
    s = dg.system("blender", blend=str(blend), thumbnail=[32, 24], samples=4,
                  parameters=[{"path": path, "low": 0.2, "high": 2.5}])
    small, big, small2 = s.image([0.3]), s.image([2.4]), s.image([0.3])
    assert np.array_equal(small, small2) and np.abs(small - big).mean() > 0.01   # the modifier re-evaluated
    with pytest.raises(ValueError, match="outside Blender's range"):
        dg.system("blender", blend=str(blend), parameters=[{"path": path, "low": 0.0, "high": 5.0}])
