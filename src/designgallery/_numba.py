"""The numba compile options of the package, named by what they allow, in one place.

- :data:`RENDER` — the renderers' kernels (lighting): ``nogil`` so threads share the pixel
  loops, NumPy's error model (no exceptions raised from a pixel), and the fast-math flags
  that let LLVM reassociate and vectorise the sums over a light's samples (about 2.7× on
  the area-light loop). No-NaN/no-inf stay off, so a degenerate sample still compares as it
  should.
- :data:`REDUCTION` — the dispersion's distance sums: reassociation and fused multiply-add
  only, so a distance is the same sum in every call (the nearest-neighbour bookkeeping
  compares distances computed at different times and must see equal values as equal).
"""
from __future__ import annotations

__all__ = ["RENDER", "REDUCTION"]

RENDER = dict(cache=True, nogil=True, error_model="numpy",
              fastmath={"reassoc", "contract", "arcp", "afn", "nsz"})
REDUCTION = dict(cache=True, fastmath={"reassoc", "contract"})
