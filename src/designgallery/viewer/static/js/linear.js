// Linear-light media: gzip-compressed float16 RGB, little-endian, rows top to bottom
// (docs/gallery-format.md). Decompressed with DecompressionStream; half floats are kept as raw
// 16-bit words (WebGL2 uploads them as HALF_FLOAT) and decoded to float32 on demand (JS path).

import { mediaUrl } from "./util.js";

const cache = new Map();

/** Fetch and gunzip a linear image → {half: Uint16Array(w*h*3), width, height}. */
export function loadLinear(rec) {
  const key = rec.path;
  if (!cache.has(key)) {
    cache.set(key, (async () => {
      const resp = await fetch(mediaUrl(rec.path));
      if (!resp.ok) throw new Error(`${rec.path}: HTTP ${resp.status}`);
      const stream = resp.body.pipeThrough(new DecompressionStream("gzip"));
      const buf = await new Response(stream).arrayBuffer();
      const n = rec.width * rec.height * 3;
      if (buf.byteLength !== n * 2) {
        throw new Error(`${rec.path}: ${buf.byteLength} bytes, expected ${n * 2} ` +
          `for ${rec.width}×${rec.height} float16 RGB`);
      }
      // little-endian words; every browser that runs this is little-endian, but be exact:
      const half = new Uint16Array(buf);
      if (new Uint8Array(new Uint16Array([1]).buffer)[0] !== 1) {
        for (let i = 0; i < n; i++) half[i] = (half[i] >> 8) | ((half[i] & 255) << 8);
      }
      return { half, width: rec.width, height: rec.height };
    })());
    cache.get(key).catch(() => cache.delete(key));
  }
  return cache.get(key);
}

let HALF_LUT = null;

/** IEEE 754 binary16 → float32 for every 16-bit pattern (a 256 KiB table, built once). */
export function halfTable() {
  if (HALF_LUT) return HALF_LUT;
  const t = new Float32Array(65536);
  for (let h = 0; h < 65536; h++) {
    const s = h & 0x8000 ? -1 : 1, e = (h >> 10) & 31, f = h & 1023;
    if (e === 0) t[h] = s * f * 2 ** -24;
    else if (e === 31) t[h] = f ? NaN : s * Infinity;
    else t[h] = s * (1 + f / 1024) * 2 ** (e - 15);
  }
  HALF_LUT = t;
  return t;
}

export function halfToFloat(half) {
  const t = halfTable(), out = new Float32Array(half.length);
  for (let i = 0; i < half.length; i++) out[i] = t[half[i]];
  return out;
}
