"""Make docs/systems/pendulum-thumbs.png: 32 dispersed pendulums' thumbnails (fig. 14 style).

Run: PYTHONPATH=src python docs/systems/pendulum_figure.py
"""
from pathlib import Path
import tempfile

import numpy as np
from PIL import Image

import designgallery as dg

system = dg.system("pendulum")
res = dg.disperse(system.space, system.map, n=32, method="evolution", trials=4000, batch=64, seed=0,
                  metric=system.metric, scale=system.scale)
with tempfile.TemporaryDirectory() as tmp:
    recs = system.render(res.inputs, Path(tmp), [f"e{i:02d}" for i in range(32)])
    thumbs = [np.asarray(Image.open(Path(tmp) / Path(r["thumb"]).name)) for r in recs]
pad = lambda im: np.pad(im, ((1, 1), (1, 1), (0, 0)), constant_values=60)
rows = [np.concatenate([pad(t) for t in thumbs[r * 8:(r + 1) * 8]], 1) for r in range(4)]
out = Path(__file__).with_name("pendulum-thumbs.png")
Image.fromarray(np.concatenate(rows, 0)).save(out, optimize=True)
print(out, f"min NN distance {res.trace['min_nn'][0]:.3f} -> {res.trace['min_nn'][-1]:.3f}")
