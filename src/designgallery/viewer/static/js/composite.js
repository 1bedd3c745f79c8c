// The palette's compositor: sum of up to 8 linear-light images, each times an RGB weight
// (intensity × colour-temperature multipliers), then tone-mapped for display:
//   display = sRGB(clip(exposure · Σ_k w_k ⊙ L_k, 0, 1))          (8-bit, as media.tonemap)
// Two interchangeable back ends with one API, setLights(lights) and render(weights, exposure):
//   GLCompositor: WebGL2; the float16 words go to a TEXTURE_2D_ARRAY as HALF_FLOAT, one
//                 fragment pass sums the layers (texelFetch, no filtering; a program per
//                 light count) and tone-maps;
//   JSCompositor: float32 loops over the decoded images and a 65536-entry tone-curve table.
// Which is faster depends on the machine (software GL in headless Chromium: JS; a real GPU: GL),
// so by default the palette times both on its first lights and keeps the faster ("auto");
// ?composite=gl or ?composite=js forces one. benchmarks/viewer.py measures both.

import { halfToFloat } from "./linear.js";

export const MAX_LIGHTS = 8;

function srgb(x) {
  return x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
}

const VS = `#version 300 es
void main() {
  vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
  gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}`;

// One fragment program per light count n, the sum written out (unrolled): SwiftShader runs the
// unrolled form about twice as fast as a loop with a uniform bound.
function fragmentShader(n) {
  let sum = "";
  for (let i = 0; i < n; i++) {
    sum += `  s += u_w[${i}] * texelFetch(u_lights, ivec3(p, ${i}), 0).rgb;\n`;
  }
  return `#version 300 es
precision highp float;
precision highp sampler2DArray;
uniform sampler2DArray u_lights;
uniform int u_height;
uniform vec3 u_w[${MAX_LIGHTS}];
uniform float u_exposure;
out vec4 o;
float srgb(float x) { return x <= 0.0031308 ? 12.92 * x : 1.055 * pow(x, 1.0 / 2.4) - 0.055; }
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  p.y = u_height - 1 - p.y;                    // image rows run top to bottom
  vec3 s = vec3(0.0);
${sum}  vec3 c = clamp(s * u_exposure, 0.0, 1.0);
  o = vec4(srgb(c.r), srgb(c.g), srgb(c.b), 1.0);
}`;
}

export class GLCompositor {
  constructor(canvas) {
    const gl = canvas.getContext("webgl2", {
      preserveDrawingBuffer: true, premultipliedAlpha: false, antialias: false, alpha: false,
      depth: false, stencil: false,
    });
    if (!gl) throw new Error("WebGL2 is not available");
    this.kind = "webgl2";
    this.canvas = canvas;
    this.gl = gl;
    this.programs = new Map();
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    this.program(1);
    this.tex = null;
    this.n = 0;
    this.layers = [];
  }

  /** The program for n lights (compiled on first use), made current. */
  program(n) {
    const gl = this.gl;
    if (!this.programs.has(n)) {
      const compile = (type, src) => {
        const sh = gl.createShader(type);
        gl.shaderSource(sh, src);
        gl.compileShader(sh);
        if (!gl.getShaderParameter(sh, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(sh));
        return sh;
      };
      const prog = gl.createProgram();
      gl.attachShader(prog, compile(gl.VERTEX_SHADER, VS));
      gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, fragmentShader(n)));
      gl.linkProgram(prog);
      if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) {
        throw new Error(gl.getProgramInfoLog(prog));
      }
      const u = Object.fromEntries(["u_lights", "u_height", "u_w", "u_exposure"]
        .map((k) => [k, gl.getUniformLocation(prog, k)]));
      gl.useProgram(prog);
      gl.uniform1i(u.u_lights, 0);
      this.programs.set(n, { prog, u });
    }
    const pr = this.programs.get(n);
    gl.useProgram(pr.prog);
    this.u = pr.u;
    return pr;
  }

  setLights(lights) {
    const gl = this.gl;
    this.n = lights.length;
    if (!lights.length) { this.layers = []; return; }
    const { width: w, height: h } = lights[0];
    const size = `${w}x${h}`;
    if (!this.tex || this.size !== size) {
      if (this.tex) gl.deleteTexture(this.tex);
      this.tex = gl.createTexture();
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex);
      gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D_ARRAY, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.RGB16F, w, h, MAX_LIGHTS);
      this.size = size;
      this.layers = [];
      this.canvas.width = w;
      this.canvas.height = h;
      gl.viewport(0, 0, w, h);
    }
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    lights.forEach((L, i) => {
      if (this.layers[i] === L.half) return;     // already in that layer
      gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, i, w, h, 1, gl.RGB, gl.HALF_FLOAT, L.half);
      this.layers[i] = L.half;
    });
  }

  render(weights, exposure) {
    const gl = this.gl;
    const w = new Float32Array(MAX_LIGHTS * 3);
    w.set(weights.subarray(0, this.n * 3));
    if (!this.n) { gl.clearColor(0, 0, 0, 1); gl.clear(gl.COLOR_BUFFER_BIT); return; }
    this.program(this.n);
    gl.uniform3fv(this.u.u_w, w);
    gl.uniform1i(this.u.u_height, this.canvas.height);
    gl.uniform1f(this.u.u_exposure, exposure);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
  }

  /** Block until the GPU (or SwiftShader) has finished: for timing only. */
  finish() {
    const px = new Uint8Array(4);
    this.gl.readPixels(0, 0, 1, 1, this.gl.RGBA, this.gl.UNSIGNED_BYTE, px);
  }
}

let TONE = null;
const TONE_N = 65535;

function toneTable() {
  if (!TONE) {
    TONE = new Uint8ClampedArray(TONE_N + 1);
    for (let i = 0; i <= TONE_N; i++) TONE[i] = Math.round(srgb(i / TONE_N) * 255);
  }
  return TONE;
}

export class JSCompositor {
  constructor(canvas) {
    this.kind = "js";
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d", { alpha: false, willReadFrequently: true });
    this.lights = [];
    this.decoded = new WeakMap();
  }

  setLights(lights) {
    this.lights = lights.map((L) => {
      if (!this.decoded.has(L.half)) this.decoded.set(L.half, halfToFloat(L.half));
      return this.decoded.get(L.half);
    });
    if (!lights.length) return;
    const { width: w, height: h } = lights[0];
    if (!this.image || this.image.width !== w || this.image.height !== h) {
      this.canvas.width = w;
      this.canvas.height = h;
      this.image = this.ctx.createImageData(w, h);
      this.image.data.fill(255);
      this.acc = new Float32Array(w * h * 3);
    }
  }

  render(weights, exposure) {
    const Ls = this.lights;
    if (!Ls.length) {
      this.ctx.fillStyle = "#000";
      this.ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
      return;
    }
    // Lights in groups of four (missing ones are a zero image with weight 0): the first groups
    // sum into `acc`, the last adds its four and tone-maps straight into the 8-bit pixels, so
    // 8 lights cost two passes over memory instead of nine.
    const acc = this.acc, n = acc.length, groups = Math.ceil(Ls.length / 4);
    if (!this.zero || this.zero.length !== n) this.zero = new Float32Array(n);
    const tone = toneTable(), out = this.image.data, N = TONE_N;
    for (let g = 0; g < groups; g++) {
      const L = [0, 1, 2, 3].map((j) => Ls[4 * g + j] || this.zero);
      const w = new Float32Array(12);
      for (let j = 0; j < 4; j++) {
        if (!Ls[4 * g + j]) continue;
        for (let c = 0; c < 3; c++) w[3 * j + c] = weights[3 * (4 * g + j) + c] * exposure;
      }
      const [A, B, C, D] = L;
      const ar = w[0], ag = w[1], ab = w[2], br = w[3], bg = w[4], bb = w[5];
      const cr = w[6], cg = w[7], cb = w[8], dr = w[9], dg = w[10], db = w[11];
      if (g < groups - 1) {
        const keep = g > 0 ? 1 : 0;
        for (let i = 0; i < n; i += 3) {
          const i1 = i + 1, i2 = i + 2;
          acc[i] = keep * acc[i] + A[i] * ar + B[i] * br + C[i] * cr + D[i] * dr;
          acc[i1] = keep * acc[i1] + A[i1] * ag + B[i1] * bg + C[i1] * cg + D[i1] * dg;
          acc[i2] = keep * acc[i2] + A[i2] * ab + B[i2] * bb + C[i2] * cb + D[i2] * db;
        }
      } else {
        const P = g > 0 ? acc : this.zero;
        for (let i = 0, q = 0; i < n; i += 3, q += 4) {
          const i1 = i + 1, i2 = i + 2;
          const r = P[i] + A[i] * ar + B[i] * br + C[i] * cr + D[i] * dr;
          const gg = P[i1] + A[i1] * ag + B[i1] * bg + C[i1] * cg + D[i1] * dg;
          const b = P[i2] + A[i2] * ab + B[i2] * bb + C[i2] * cb + D[i2] * db;
          out[q] = tone[r >= 1 ? N : r > 0 ? (r * N + 0.5) | 0 : 0];
          out[q + 1] = tone[gg >= 1 ? N : gg > 0 ? (gg * N + 0.5) | 0 : 0];
          out[q + 2] = tone[b >= 1 ? N : b > 0 ? (b * N + 0.5) | 0 : 0];
        }
      }
    }
    this.ctx.putImageData(this.image, 0, 0);
  }

  /** Read a pixel back so the composite is surely on the canvas (timing only). */
  finish() {
    this.ctx.getImageData(0, 0, 1, 1);
  }
}

/** Compositors to choose from: kind "gl" (JS where WebGL2 is missing), "js", or "auto" (both). */
export function makeCompositors(kind = "auto") {
  const out = [];
  if (kind !== "js") {
    try { out.push(new GLCompositor(document.createElement("canvas"))); } catch (e) {
      console.warn(`palette: ${e.message}; using the JS compositor`);
    }
  }
  if (kind !== "gl" || !out.length) out.push(new JSCompositor(document.createElement("canvas")));
  return out;
}

/** Time `reps` finished frames of each compositor on the same input; fastest first. */
export function race(comps, lights, weights, exposure, reps = 3) {
  const ms = comps.map((c) => {
    c.setLights(lights);
    c.render(weights, exposure);                   // warm-up: upload, decode, JIT
    c.finish();
    const t0 = performance.now();
    for (let r = 0; r < reps; r++) { c.render(weights, exposure); c.finish(); }
    return (performance.now() - t0) / reps;
  });
  const order = comps.map((c, i) => i).sort((a, b) => ms[a] - ms[b]);
  return { best: comps[order[0]], ms: Object.fromEntries(comps.map((c, i) => [c.kind, ms[i]])) };
}
