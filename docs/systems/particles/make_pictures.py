"""Regenerate the pictures of docs/systems/particles.md:

    PYTHONPATH=src python docs/systems/particles/make_pictures.py
"""
from pathlib import Path

import numpy as np

import designgallery as dg
from designgallery.media import write_png

HERE = Path(__file__).parent
s = dg.system("particles")
draft = np.array([[s.draft[n] for n in s.space.names]])
# the first draft: a still at midway, large (the paper's fig. 8)
write_png(HERE / "draft.png", s.frames(draft, [s.steps // 2], size=(320, 240))[0, 0])
# the draft's animation, every 4th frame
anim = s.frames(draft)[0]
write_png(HERE / "draft-frames.png", np.concatenate(list(anim[3::8]), axis=1))
# eight random variations over the neighbourhood (the start of the dispersion), midway stills
X = s.space.sample(8, rng=1)
th = s.frames(X, [s.steps // 2])[:, 0]
write_png(HERE / "variations.png", np.concatenate([np.concatenate(list(th[:4]), 1),
                                                   np.concatenate(list(th[4:]), 1)], 0))
# one variation at the two instants the output vector looks at
two = s.frames(X[2:3], [s.steps // 2, s.steps])[0]
write_png(HERE / "instants.png", np.concatenate(list(two), axis=1))
