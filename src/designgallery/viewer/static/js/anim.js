// Animations in slots (§4.1): sprite sheets (docs/gallery-format.md) drawn on
// <canvas class="dg-anim" data-entry=ID>; all play together from one clock, so they stay in sync.

import { el, mediaUrl } from "./util.js";

const sheets = new Map();

function sheet(path) {
  if (!sheets.has(path)) {
    const img = new Image();
    img.src = mediaUrl(path);
    sheets.set(path, img.decode().then(() => img));
  }
  return sheets.get(path);
}

export class Animator {
  constructor() {
    this.items = new Set();
    this.playing = false;
    this.t0 = 0;
    this._tick = (now) => this._frame(now);
  }

  /** A canvas showing entry `id`'s animation record `rec`; frame 0 until played. */
  canvas(id, rec) {
    const c = el("canvas", { class: "dg-anim", width: String(rec.width),
      height: String(rec.height), dataset: { entry: id, frame: "-1" } });
    const item = { canvas: c, rec, ctx: c.getContext("2d"), img: null, shown: -1 };
    sheet(rec.path).then((img) => {
      item.img = img;
      this._draw(item, this.playing ? this._index(item, performance.now()) : 0);
    }).catch((e) => console.error(`animation ${rec.path}: ${e}`));
    this.items.add(item);
    return c;
  }

  drop(canvas) {
    for (const it of this.items) if (it.canvas === canvas) this.items.delete(it);
    if (!this.items.size) this.stop();
  }

  _index(item, now) {
    const f = Math.floor(((now - this.t0) / 1000) * item.rec.fps);
    return ((f % item.rec.frames) + item.rec.frames) % item.rec.frames;
  }

  _draw(item, f) {
    if (!item.img || f === item.shown) return;
    const { width: w, height: h, columns } = item.rec;
    const sx = (f % columns) * w, sy = Math.floor(f / columns) * h;
    item.ctx.drawImage(item.img, sx, sy, w, h, 0, 0, w, h);
    item.shown = f;
    item.canvas.dataset.frame = String(f);
  }

  _frame(now) {
    if (!this.playing) return;
    for (const it of this.items) this._draw(it, this._index(it, now));
    requestAnimationFrame(this._tick);
  }

  /** Play every animation from frame 0 on one clock. */
  play() {
    this.t0 = performance.now();
    this.playing = true;
    document.body.classList.add("dg-playing");
    requestAnimationFrame(this._tick);
  }

  stop() {
    this.playing = false;
    document.body.classList.remove("dg-playing");
  }

  toggle() {
    if (this.playing) this.stop(); else this.play();
  }
}
