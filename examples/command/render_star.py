#!/usr/bin/env python3
"""A stand-in for an external renderer: draws a star from a JSON parameter file.

Usage: render_star.py PARAMS.json OUTPUT.json [IMAGE.png]

Writes the output vector (a 12x10 luminance thumbnail, 120 values) as JSON, and the
picture as PNG when a path is given. Any program that follows this contract (Blender,
Houdini, a simulator) can be the mapping of a Design Gallery.
"""
import json
import math
import sys

from PIL import Image, ImageDraw


def main(params_path, output_path, image_path=None):
    p = json.load(open(params_path))
    w, h = 256, 200
    img = Image.new("RGB", (w, h), (12, 12, 16))
    d = ImageDraw.Draw(img)
    k = int(p["points"])
    cx, cy = w * p["x"], h * p["y"]
    r_out = p["radius"] * h * 0.5
    r_in = r_out * p["pinch"]
    pts = []
    for i in range(2 * k):
        r = r_out if i % 2 == 0 else r_in
        a = math.pi * i / k + p["spin"]
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
    hue = p["hue"]
    colour = tuple(int(255 * (0.5 + 0.5 * math.cos(2 * math.pi * (hue + s)))) for s in (0, 1 / 3, 2 / 3))
    d.polygon(pts, fill=colour)
    small = img.convert("L").resize((12, 10), Image.BOX)
    json.dump({"output": [v / 255 for v in small.getdata()]}, open(output_path, "w"))
    if image_path:
        img.save(image_path)


if __name__ == "__main__":
    main(*sys.argv[1:])
