// Colour temperature → linear-RGB multipliers; the same function as
// designgallery/viewer/_colour.py. Kim et al. (2002) cubic fit of the Planckian locus
// (1667–25000 K) → XYZ (Y = 1) → linear sRGB,
// divided by the value at 6500 K (neutral), clipped at 0, scaled to unit Rec. 709 luminance.

export const T_MIN = 1667, T_MAX = 25000, T_NEUTRAL = 6500;

function planckXY(t) {
  t = Math.min(T_MAX, Math.max(T_MIN, t));
  const t2 = t * t, t3 = t2 * t;
  const x = t <= 4000
    ? -0.2661239e9 / t3 - 0.2343589e6 / t2 + 0.8776956e3 / t + 0.179910
    : -3.0258469e9 / t3 + 2.1070379e6 / t2 + 0.2226347e3 / t + 0.240390;
  const x2 = x * x, x3 = x2 * x;
  let y;
  if (t <= 2222) y = -1.1063814 * x3 - 1.34811020 * x2 + 2.18555832 * x - 0.20219683;
  else if (t <= 4000) y = -0.9549476 * x3 - 1.37418593 * x2 + 2.09137015 * x - 0.16748867;
  else y = 3.0817580 * x3 - 5.87338670 * x2 + 3.75112997 * x - 0.37001483;
  return [x, y];
}

function rawRgb(t) {
  const [x, y] = planckXY(t);
  const X = x / y, Y = 1, Z = (1 - x - y) / y;
  return [
    3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z,
    -0.9692660 * X + 1.8760108 * Y + 0.0415560 * Z,
    0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z,
  ];
}

const NEUTRAL = rawRgb(T_NEUTRAL);

export function kelvinToRgb(t) {
  const r = rawRgb(t);
  const m = r.map((v, i) => Math.max(0, v / NEUTRAL[i]));
  const lum = 0.2126 * m[0] + 0.7152 * m[1] + 0.0722 * m[2];
  return m.map((v) => v / lum);
}
