// The map interface of §3.3 / fig. 5: thumbnails at their MDS coordinates in a central panel
// that pans (drag) and zooms (wheel); clicking a thumbnail brings up its full-size image, which
// can be dragged into one of the gallery slots around the panel. Hovering a slot highlights its
// thumbnail and vice versa (util.linkHover); lines from slots to thumbnails can be switched on.

import { draggable, dropTarget, el, picture, svgEl } from "./util.js";

const SLOTS = { top: 6, left: 3, right: 3, bottom: 6 };
const THUMB_W = 64;

export class MapView {
  constructor(gallery, { palette = null, animator, onChoose = () => {}, onPopup = () => {},
    onLarge = () => {} } = {}) {
    this.gallery = gallery;
    this.palette = palette;
    this.animator = animator;
    this.onChoose = onChoose;
    this.onPopup = onPopup;
    this.onLarge = onLarge;
    this.hasAnim = gallery.entries.some((e) => e.media && e.media.animation);
    this.view = { s: 1, tx: 0, ty: 0 };
    this.world = el("div", { id: "dg-world" });
    this.preview = el("div", { id: "dg-preview", hidden: true });
    this.panel = el("div", { id: "dg-panel" }, this.world, this.preview);
    this.lines = svgEl("svg", { id: "dg-lines" });
    this.linesOn = el("input", { type: "checkbox", id: "dg-lines-toggle" });
    this.slots = [];
    const side = (name) => {
      const box = el("div", { class: `dg-slots dg-slots-${name}` });
      for (let i = 0; i < SLOTS[name]; i++) box.append(this._slot(this.slots.length));
      return box;
    };
    const top = side("top"), left = side("left"), right = side("right"), bottom = side("bottom");
    this.root = el("section", { id: "dg-map" }, top, left, this.panel, right, bottom, this.lines,
      el("label", { class: "dg-lines-label dg-quiet" }, this.linesOn, " lines"));
    this.linesOn.addEventListener("change", () => this.drawLines());
    this._panZoom();
  }

  mount(parent) {
    parent.append(this.root);
    if (this.palette) parent.append(this.palette.root);
    const done = this._layout();
    new ResizeObserver(() => this.drawLines()).observe(this.root);
    return done;
  }

  _layout() {
    const coords = this.gallery.arrangement.coords;
    const ids = this.gallery.entries.map((e) => e.id).filter((id) => coords[id]);
    const xs = ids.map((id) => coords[id][0]), ys = ids.map((id) => coords[id][1]);
    const x0 = Math.min(...xs), x1 = Math.max(...xs);
    const y0 = Math.min(...ys), y1 = Math.max(...ys);
    const W = this.panel.clientWidth || 800, H = this.panel.clientHeight || 500, m = 50;
    const k = Math.min((W - 2 * m) / (x1 - x0 || 1), (H - 2 * m) / (y1 - y0 || 1));
    const ox = (W - k * (x1 - x0)) / 2, oy = (H - k * (y1 - y0)) / 2;
    const imgs = ids.map((id) => {
      const entry = this.gallery.byId.get(id);
      const x = ox + k * (coords[id][0] - x0), y = oy + k * (y1 - coords[id][1]);  // y up
      const img = el("img", { class: "dg-thumb", src: picture(entry, "thumb"), alt: id,
        draggable: "false", decoding: "async", title: id,
        dataset: { entry: id, hover: "", x: x.toFixed(2), y: y.toFixed(2) } });
      img.style.left = `${x - THUMB_W / 2}px`;
      img.style.top = `${y - THUMB_W * 0.39}px`;
      img.style.width = `${THUMB_W}px`;
      img.addEventListener("click", () => this.show(id));
      img.addEventListener("dblclick", () => this.onLarge(id));
      draggable(img, () => id, () => picture(entry, "thumb"));
      return img;
    });
    this.world.replaceChildren(...imgs);
    this._apply();
    return Promise.all(imgs.map((i) => i.decode().catch(() => null)));
  }

  /** Bring up the full-size image of `id` over the panel, ready to be dragged to a slot. */
  show(id) {
    const entry = this.gallery.byId.get(id);
    const img = el("img", { src: picture(entry, "full"), alt: id, draggable: "false",
      dataset: { entry: id } });
    draggable(img, () => id, () => picture(entry, "thumb"));
    img.addEventListener("dblclick", () => this.onLarge(id));
    const close = el("button", { type: "button", class: "dg-remove", text: "×", title: "close" });
    close.addEventListener("click", () => { this.preview.hidden = true; });
    const info = el("button", { type: "button", class: "dg-info-btn", text: "i",
      title: "parameters" });
    info.addEventListener("click", () => this.onPopup(id));
    this.preview.replaceChildren(img, el("div", { class: "dg-caption dg-quiet" },
      `${id} — drag into a slot`, info, close));
    this.preview.dataset.entry = id;
    this.preview.hidden = false;
    for (const t of this.world.children) t.classList.toggle("dg-chosen", t.dataset.entry === id);
    this.onChoose(id);
  }

  _slot(i) {
    const slot = el("div", { class: "dg-slot", dataset: { slot: String(i) } });
    dropTarget(slot, (id) => this.put(id, i));
    slot.addEventListener("click", (ev) => {
      if (!slot.dataset.entry || ev.target.closest("button")) return;
      this.onChoose(slot.dataset.entry);
      if (this.hasAnim) this.animator.toggle(); else this.onPopup(slot.dataset.entry);
    });
    slot.addEventListener("dblclick", () => slot.dataset.entry && this.onLarge(slot.dataset.entry));
    this.slots.push(slot);
    return slot;
  }

  /** Put entry `id` into gallery slot `i`. */
  put(id, i) {
    const slot = this.slots[i], entry = this.gallery.byId.get(id);
    this.clear(i);
    const anim = entry.media && entry.media.animation;
    const pic = anim ? this.animator.canvas(id, anim)
      : el("img", { src: picture(entry, "full"), alt: id, draggable: "false",
        dataset: { entry: id } });
    const info = el("button", { type: "button", class: "dg-info-btn", text: "i",
      title: "parameters" });
    info.addEventListener("click", () => this.onPopup(id));
    const rm = el("button", { type: "button", class: "dg-remove", text: "×", title: "remove" });
    rm.addEventListener("click", () => this.clear(i));
    slot.replaceChildren(pic, info, rm);
    slot.dataset.entry = id;
    slot.dataset.hover = "";
    for (const e of document.querySelectorAll(".dg-hl")) e.classList.remove("dg-hl");
    this.drawLines();
  }

  clear(i) {
    const slot = this.slots[i];
    const c = slot.querySelector("canvas.dg-anim");
    if (c) this.animator.drop(c);
    slot.replaceChildren();
    delete slot.dataset.entry;
    delete slot.dataset.hover;
    slot.classList.remove("dg-hl");
    this.drawLines();
  }

  // ----------------------------------------------------------------- pan and zoom
  _apply() {
    const { s, tx, ty } = this.view;
    this.world.style.transform = `translate(${tx}px, ${ty}px) scale(${s})`;
    this.world.dataset.scale = s.toFixed(4);
    this.world.dataset.tx = tx.toFixed(1);
    this.world.dataset.ty = ty.toFixed(1);
    this.drawLines();
  }

  /** Zoom by `factor` about panel point (cx, cy) in CSS pixels. */
  zoom(factor, cx, cy) {
    const v = this.view;
    const s = Math.min(40, Math.max(0.2, v.s * factor));
    const f = s / v.s;
    v.tx = cx - (cx - v.tx) * f;
    v.ty = cy - (cy - v.ty) * f;
    v.s = s;
    this._apply();
  }

  _panZoom() {
    const p = this.panel;
    p.addEventListener("wheel", (e) => {
      e.preventDefault();
      const r = p.getBoundingClientRect();
      this.zoom(Math.exp(-e.deltaY * 0.0015), e.clientX - r.left, e.clientY - r.top);
    }, { passive: false });
    p.addEventListener("pointerdown", (e) => {
      if (e.button !== 0 || e.target !== p && e.target !== this.world) return;
      const x0 = e.clientX, y0 = e.clientY, { tx, ty } = this.view;
      p.classList.add("dg-panning");
      try { p.setPointerCapture(e.pointerId); } catch (_) { /* synthetic */ }
      const move = (m) => {
        this.view.tx = tx + m.clientX - x0;
        this.view.ty = ty + m.clientY - y0;
        this._apply();
      };
      const up = () => {
        p.classList.remove("dg-panning");
        window.removeEventListener("pointermove", move);
        window.removeEventListener("pointerup", up);
      };
      window.addEventListener("pointermove", move);
      window.addEventListener("pointerup", up);
    });
  }

  // ----------------------------------------------------------------- lines
  drawLines() {
    if (!this.linesOn.checked) { this.lines.replaceChildren(); return; }
    const R = this.root.getBoundingClientRect(), P = this.panel.getBoundingClientRect();
    const out = [];
    for (const slot of this.slots) {
      const id = slot.dataset.entry;
      if (!id) continue;
      const t = this.world.querySelector(`.dg-thumb[data-entry="${CSS.escape(id)}"]`);
      if (!t) continue;
      const a = slot.getBoundingClientRect(), b = t.getBoundingClientRect();
      const bx = Math.min(Math.max(b.left + b.width / 2, P.left), P.right);
      const by = Math.min(Math.max(b.top + b.height / 2, P.top), P.bottom);
      out.push(svgEl("line", { class: "dg-line", "data-entry": id,
        x1: a.left + a.width / 2 - R.left, y1: a.top + a.height / 2 - R.top,
        x2: bx - R.left, y2: by - R.top }));
    }
    this.lines.setAttribute("width", R.width);
    this.lines.setAttribute("height", R.height);
    this.lines.replaceChildren(...out);
  }
}
