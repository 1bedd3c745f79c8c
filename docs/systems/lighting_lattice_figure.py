"""Make docs/systems/lighting/lattice.png: where the shadow lattice sends rays.

For a shadowed point light and an area light of the demo room at 512 × 400: the image, and
the same image dimmed with the lattice's probe pixels (blue, every 4th pixel; for the area
light also the fine level's, every 2nd pixel in the cells holding a penumbra's edge, in
yellow) and the pixels left to per-pixel tracing (red: silhouettes, creases, shadow edges,
sharp penumbrae).

Run: PYTHONPATH=src python docs/systems/lighting_lattice_figure.py
"""
from pathlib import Path

import numpy as np
from PIL import Image

from designgallery.media import tonemap
from designgallery.systems.lighting import LightingSystem
from designgallery.systems.lighting import _render as R
from designgallery.systems.lighting._constants import TRACE, UNPROBED
from designgallery.systems.lighting._lattice import _geometry, classify, lattice_state

system = LightingSystem(positions=60)
C = system.candidates()
G = system.gbuffer(512, 400)
panels = []
for kind in ("point", "area-large"):
    X = C[C[:, 6] == [t.name for t in system.types].index(kind)]
    L = R.light_arrays(X, system.types, full=True)
    Y = R.render_lights(system.tracer, G, L, system.r0)
    x = X[int(np.argmax(Y.mean(axis=(1, 2, 3))))][None]      # the brightest of its type
    L = R.light_arrays(x, system.types, full=True)
    img = R.render_lights(system.tracer, G, L, system.r0)[0]
    group_of, group_light, group_area = R._groups(L)
    K = R.light_constants(L)
    levels = lattice_state(system.tracer, G, K, float(system.r0), group_light, group_area, 4, G.eps,
                           system.tracer.origin.astype(float))
    vis = np.full((G.n, len(group_light)), TRACE, np.float32)
    for level in levels:
        classify(0, vis, level, group_area, G.P, G.N, K, group_light)
    traced = (vis[:, 0] < 0) & G.hit
    rgb = tonemap(img, system.exposure)
    over = (rgb * 0.45).astype(np.uint8).reshape(-1, 3)
    over[traced] = (230, 40, 40)
    if len(levels) > 1:                                    # the fine level's probes (not the coarse ones)
        cpx2 = _geometry(G, 2)[2]
        fine = (levels[1].state[:, 0] != UNPROBED) & (levels[1].kind[cpx2] == 1)
        over[cpx2[fine]] = (250, 210, 40)
    over[levels[0].kind == 1] = (60, 120, 255)
    panels.append(np.concatenate([rgb, over.reshape(rgb.shape)], 1))
    print(f"{kind}: {traced.mean():.1%} of pixels traced per pixel")
gap = np.full((6, panels[0].shape[1], 3), 255, np.uint8)
out = Path(__file__).parent / "lighting" / "lattice.png"
Image.fromarray(np.concatenate([panels[0], gap, panels[1]], 0)).save(out, optimize=True)
print(out)
