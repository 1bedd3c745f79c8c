// The map interface of §3.3 / fig. 5: thumbnails at their MDS coordinates in a central panel
// that pans (drag) and zooms (wheel); clicking a thumbnail brings up its full-size image, which
// can be dragged into one of the gallery slots around the panel. Hovering a slot highlights its
// thumbnail and vice versa (util.linkHover); lines from slots to thumbnails can be switched on.
// Two layouts: "mds", the raw classical-scaling positions (thumbnails may overlap), and "grid",
// the same positions assigned to distinct grid cells at build time (arrangement.grid; computed
// here by grid.js for galleries written without one), sized so that every thumbnail fits the
// panel. Thumbnails come from one sheet per picture (gallery.atlas: one request instead of n)
// or, without one, from their own files; setStage() shows every thumbnail at one stage of its
// animation (system.stages).

import { gridLayout } from "./grid.js";
import { draggable, dropTarget, el, mediaUrl, picture, svgEl } from "./util.js";

const SLOTS = { top: 6, left: 3, right: 3, bottom: 6 };
const THUMB_W = 64;
const GRID_MARGIN = { x: 8, top: 8, bottom: 24 };      // bottom: clear of the "lines" toggle
const GRID_FILL = 0.94;                                // thumbnail / cell pitch: a thin gap

/** Load and decode an image; resolves to it (or null when it cannot be had). */
function loaded(url) {
  const im = new Image();
  im.src = url;
  return im.decode().then(() => im, () => null);
}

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
    const arr = gallery.arrangement;
    this.layout = arr.grid && arr.layout === "grid" ? "grid" : "mds";
    this.stage = "";                                     // "": the thumbnail; else a stage name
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

  /** Make one element per mapped entry, load the pictures, place them; resolves when drawn. */
  async _layout() {
    const coords = this.gallery.arrangement.coords;
    this.ids = this.gallery.entries.map((e) => e.id).filter((id) => coords[id]);
    this.thumbs = new Map(this.ids.map((id) => {
      const entry = this.gallery.byId.get(id);
      const t = el("div", { class: "dg-thumb", role: "img", "aria-label": id, title: id,
        dataset: { entry: id, hover: "" } });
      t.addEventListener("click", () => this.show(id));
      t.addEventListener("dblclick", () => this.onLarge(id));
      draggable(t, () => id, () => picture(entry, "thumb"));
      return [id, t];
    }));
    this.world.replaceChildren(...this.thumbs.values());
    await this._paint();
    this._place();
  }

  /** Pictures of the current stage: from its sheet when there is one, else file by file. */
  async _paint() {
    const name = this.stage || "thumb";
    const url = (id) => {
      const m = this.gallery.byId.get(id).media || {};
      return this.stage ? mediaUrl(m.stages && m.stages[this.stage]) : picture({ media: m }, "thumb");
    };
    const sheet = (this.gallery.atlas || {})[name];
    const index = sheet ? new Map(sheet.entries.map((id, k) => [id, k])) : new Map();
    const img = sheet ? await loaded(mediaUrl(sheet.path)) : null;
    const single = img ? [] : await Promise.all(this.ids.map((id) => loaded(url(id))));
    this.aspect = new Map();
    this.ids.forEach((id, k) => {
      const t = this.thumbs.get(id), st = t.style, src = url(id);
      t.dataset.src = src || "";
      t.dataset.stage = this.stage;
      if (img && index.has(id)) {              // a tile of the sheet, scaled in _place()
        const q = index.get(id);
        t.dataset.tile = `${q % sheet.columns},${Math.floor(q / sheet.columns)}`;
        st.backgroundImage = `url("${img.src}")`;
        this.aspect.set(id, sheet.height / sheet.width);
      } else {
        delete t.dataset.tile;
        st.backgroundImage = src ? `url("${src}")` : "none";
        st.backgroundSize = "100% 100%";
        st.backgroundPosition = "0 0";
        const im = single[k];
        this.aspect.set(id, im && im.naturalWidth ? im.naturalHeight / im.naturalWidth : 0.78);
      }
    });
    this.sheet = img ? sheet : null;
    this.world.dataset.stage = this.stage;
    this.world.dataset.sheet = img ? sheet.path : "";
  }

  /** Position and size every thumbnail for the current layout, at zoom 1. */
  _place() {
    const arr = this.gallery.arrangement, coords = arr.coords;
    const W = this.panel.clientWidth || 800, H = this.panel.clientHeight || 500;
    const pos = new Map();
    let w = THUMB_W;
    if (this.layout === "grid") {
      const { columns: C, rows: R, cells } = this.grid();
      const maxA = Math.max(...this.aspect.values());
      const pw = (W - 2 * GRID_MARGIN.x) / C, ph = (H - GRID_MARGIN.top - GRID_MARGIN.bottom) / R;
      const pitch = Math.min(pw, ph / maxA);     // square-ish cells of the thumbnails' shape
      w = Math.floor(pitch * GRID_FILL);
      const gx = (W - C * pitch) / 2;
      const gy = GRID_MARGIN.top + (H - GRID_MARGIN.top - GRID_MARGIN.bottom - R * pitch * maxA) / 2;
      for (const id of this.ids) {
        const [c, r] = cells[id];
        pos.set(id, [gx + (c + 0.5) * pitch, gy + (r + 0.5) * pitch * maxA]);
      }
    } else {
      const xs = this.ids.map((id) => coords[id][0]), ys = this.ids.map((id) => coords[id][1]);
      const x0 = Math.min(...xs), x1 = Math.max(...xs);
      const y0 = Math.min(...ys), y1 = Math.max(...ys);
      const m = 50;
      const k = Math.min((W - 2 * m) / (x1 - x0 || 1), (H - 2 * m) / (y1 - y0 || 1));
      const ox = (W - k * (x1 - x0)) / 2, oy = (H - k * (y1 - y0)) / 2;
      for (const id of this.ids) {
        pos.set(id, [ox + k * (coords[id][0] - x0), oy + k * (y1 - coords[id][1])]);  // y up
      }
    }
    const sheet = this.sheet;
    for (const id of this.ids) {
      const t = this.thumbs.get(id), st = t.style, [x, y] = pos.get(id);
      const h = w * this.aspect.get(id);
      t.dataset.x = x.toFixed(2);
      t.dataset.y = y.toFixed(2);
      Object.assign(st, { left: `${x - w / 2}px`, top: `${y - h / 2}px`, width: `${w}px`,
        height: `${h}px` });
      if (sheet && t.dataset.tile) {
        const [q, r] = t.dataset.tile.split(",").map(Number), f = w / sheet.width;
        st.backgroundSize = `${sheet.columns * w}px auto`;
        st.backgroundPosition = `${-q * w}px ${-r * sheet.height * f}px`;
      }
    }
    this.world.dataset.layout = this.layout;
    this.view = { s: 1, tx: 0, ty: 0 };
    this._apply();
  }

  /** The grid: the gallery's own (arrangement.grid), else computed here once. */
  grid() {
    const arr = this.gallery.arrangement;
    if (!this._grid) {
      this._grid = arr.grid ? { ...arr.grid, source: "gallery" }
        : gridLayout(arr.coords, this.ids);
      this.world.dataset.gridSource = this._grid.source;
    }
    return this._grid;
  }

  /** Switch between the raw MDS positions ("mds") and the grid cells ("grid"). */
  setLayout(layout) {
    this.layout = layout === "grid" ? "grid" : "mds";
    this._place();
  }

  /** Show every thumbnail at `stage` (a name in system.stages; "" for the thumbnail itself). */
  async setStage(stage) {
    this.stage = stage || "";
    await this._paint();
    this._place();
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
