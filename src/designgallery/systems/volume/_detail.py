"""The pop-up picture of an entry (paper fig. 3): its opacity curve over the colour bands.

Drawn with Pillow: the data histogram (log counts, grey) behind the plot, the background
(at or below the floor, always transparent) as a blue bar on the axis, the opacity as a
function of data value (white; for the protein the unfiltered polyline and its control
points in grey, the low-pass-filtered curve in white, both placed at the data values their
histogram-warped axis reaches), and under it the strip of colour
subranges (protein: red … magenta between the sorted breakpoints; CT: the four tissue
classes, labelled). The x axis is labelled in the data file's units.
"""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from . import _transfer as TF

__all__ = ["detail_image"]

_WIDTH, _HEIGHT = 360, 240
_LEFT, _RIGHT, _TOP, _BOTTOM = 34, 10, 10, 62  # plot margins
_STRIP = 20


def _log_counts(system, lo, hi):
    c = system._prepare()
    if "hist" not in c:
        counts, _ = np.histogram(c["params"].vol, bins=120, range=(lo, hi))
        c["hist"] = np.log1p(counts) / max(np.log1p(counts).max(), 1e-9)
    return c["hist"]


def detail_image(system, x) -> Image.Image:
    """A ``360 × 240`` RGB image of the transfer functions of input vector ``x``."""
    x = np.asarray(x, float)
    p = system._prepare()["params"]
    lo, hi = p.lo, p.hi
    im = Image.new("RGB", (_WIDTH, _HEIGHT), (24, 24, 28))
    d = ImageDraw.Draw(im)
    pw, ph = _WIDTH - _LEFT - _RIGHT, _HEIGHT - _TOP - _BOTTOM

    def sx(v):
        return _LEFT + (np.asarray(v, float) - lo) / (hi - lo) * pw

    def sy(a):
        return _TOP + (1 - np.asarray(a, float)) * ph

    hist = _log_counts(system, lo, hi)
    bw = pw / len(hist)
    for i, hv in enumerate(hist):
        if hv > 0:
            d.rectangle([_LEFT + i * bw, _TOP + ph * (1 - hv), _LEFT + (i + 1) * bw - 1, _TOP + ph],
                        fill=(58, 58, 66))
    d.rectangle([_LEFT, _TOP, _LEFT + pw, _TOP + ph], outline=(110, 110, 120))
    for a in (0.25, 0.5, 0.75):
        d.line([_LEFT, sy(a), _LEFT + pw, sy(a)], fill=(45, 45, 52))
    d.text((4, _TOP - 2), "1", fill=(180, 180, 190))
    d.text((4, _TOP + ph - 10), "0", fill=(180, 180, 190))
    d.text((2, _TOP + ph / 2 - 6), "op", fill=(180, 180, 190))

    floor = system._prepare()["floor"]
    if floor is not None:  # the background: transparent whatever the input vector
        d.rectangle([_LEFT, _TOP + ph - 3, sx(floor), _TOP + ph], fill=(90, 90, 150))
    if system.name == "protein":
        # the curve lives on the histogram-warped axis: drawn at the data values it reaches
        xs, ys = x[0:16:2], x[1:16:2]
        o = np.argsort(xs, kind="mergesort")
        xs, ys = system.curve_values(xs[o]), ys[o]
        raw_x = np.concatenate([system.curve_values([0.0]), xs, [hi]])
        raw_y = np.concatenate([[x[16]], ys, [x[17]]])
        d.line(list(zip(sx(raw_x), sy(raw_y))), fill=(130, 130, 140), width=1)
        for u, v in zip(sx(xs), sy(ys)):
            d.ellipse([u - 3, v - 3, u + 3, v + 3], outline=(200, 200, 210))
        vals = system.curve_values()
        curve = TF.protein_opacity(x, system._options["lowpass"])
        d.line(list(zip(sx(vals), sy(curve))), fill=(255, 255, 255), width=2)
        edges = np.concatenate([[lo], system.curve_values(np.sort(x[18:23])), [hi]])
        colours, names = TF.PROTEIN_COLOURS, TF.PROTEIN_COLOUR_NAMES
        label = False
    else:
        xs = system.control_x
        ys = np.clip(x, 0, 1)
        vals = np.linspace(lo, hi, 600)
        op = TF.ct_opacity(ys, xs, vals)
        if floor is not None:
            op[vals <= floor] = 0.0
        d.line(list(zip(sx(vals), sy(op))), fill=(255, 255, 255), width=2)
        for u, v in zip(sx(xs), sy(ys)):
            d.ellipse([u - 3, v - 3, u + 3, v + 3], outline=(200, 200, 210))
        edges = np.concatenate([[lo], system.boundaries, [hi]])
        colours, names = TF.CT_COLOURS, TF.CT_CLASSES
        label = True
    y0 = _TOP + ph + 6
    for k in range(len(edges) - 1):
        a, b = sx(edges[k]), sx(edges[k + 1])
        if b <= a:
            continue
        col = tuple(int(255 * c) for c in colours[k])
        d.rectangle([a, y0, b, y0 + _STRIP], fill=col)
        if label and b - a > 22:
            d.text((a + 2, y0 + 4), names[k], fill=(0, 0, 0))
    d.rectangle([_LEFT, y0, _LEFT + pw, y0 + _STRIP], outline=(110, 110, 120))
    f_lo, f_hi = system.to_file_units([lo, hi])
    d.text((_LEFT, y0 + _STRIP + 4), f"{f_lo:.4g}", fill=(180, 180, 190))
    txt = f"{f_hi:.4g}"
    d.text((_LEFT + pw - 6 * len(txt), y0 + _STRIP + 4), txt, fill=(180, 180, 190))
    cap = "data value" + (f" ({system.volume.units})" if system.volume.units else "")
    d.text((_LEFT + pw / 2 - 3 * len(cap), y0 + _STRIP + 4), cap, fill=(180, 180, 190))
    return im
