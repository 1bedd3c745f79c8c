// The hierarchy interface of §2.3 / fig. 2: a row of w medium-size images; clicking one shows
// its w children in the next row, down to level h. Clicking a chosen image again (or a double
// click) shows it full-size. Images can be dragged to the palette when the gallery has one.
// setStage() shows every image at one stage of its animation (system.stages; "" for the
// medium images themselves).

import { draggable, el, mediaUrl, picture } from "./util.js";

export class HierarchyView {
  constructor(gallery, { palette = null, onChoose = () => {}, onLarge = () => {} } = {}) {
    this.gallery = gallery;
    this.palette = palette;
    this.onChoose = onChoose;
    this.onLarge = onLarge;
    const arr = gallery.arrangement;
    this.height = Math.max(1, arr.height || depth(arr.roots));
    this.rows = Array.from({ length: this.height }, (_, level) =>
      el("div", { class: "dg-row", dataset: { level: String(level) } }));
    this.path = [];                                      // chosen node per level
    this.stage = "";
    this.root = el("section", { id: "dg-hierarchy" }, ...this.rows);
  }

  /** Fill row 0; resolves when its images are decoded (the first paint). */
  mount(parent) {
    parent.append(this.root);
    if (this.palette) parent.append(this.palette.root);
    return this._fill(0, this.gallery.arrangement.roots);
  }

  _cell(node, level) {
    const entry = this.gallery.byId.get(node.entry);
    const img = el("img", { src: this._src(entry), alt: node.entry, draggable: "false",
      decoding: "async", dataset: { entry: node.entry, stage: this.stage } });
    const cell = el("figure", { class: "dg-cell", tabindex: "0",
      dataset: { entry: node.entry, level: String(level), hover: "" },
      title: `${node.entry}${node.children.length ? ` · ${node.children.length} below` : ""}` },
    img);
    cell.addEventListener("click", () => this.choose(level, node));
    cell.addEventListener("dblclick", () => this.onLarge(node.entry));
    cell.addEventListener("keydown", (e) => {
      if (e.key === "Enter") this.choose(level, node);
      if (e.key === " ") { e.preventDefault(); this.onLarge(node.entry); }
    });
    if (this.palette && this.palette.accepts(node.entry)) {
      draggable(cell, () => node.entry, () => picture(entry, "thumb"));
    }
    return cell;
  }

  _src(entry) {
    const st = this.stage && entry.media && entry.media.stages;
    return st ? mediaUrl(st[this.stage]) : picture(entry, "medium");
  }

  /** Show every image, in every row shown now or later, at `stage`; resolves when decoded. */
  setStage(stage) {
    this.stage = stage || "";
    this.root.dataset.stage = this.stage;
    const imgs = [...this.root.querySelectorAll(".dg-cell img")];
    for (const img of imgs) {
      img.src = this._src(this.gallery.byId.get(img.dataset.entry));
      img.dataset.stage = this.stage;
    }
    return Promise.all(imgs.map((i) => i.decode().catch(() => null)));
  }

  _fill(level, nodes) {
    const row = this.rows[level];
    const cells = nodes.map((n) => this._cell(n, level));
    row.replaceChildren(...cells);
    for (let l = level + 1; l < this.rows.length; l++) this.rows[l].replaceChildren();
    return Promise.all(cells.map((c) => c.firstChild.decode().catch(() => null)));
  }

  /** Choose `node` at `level`: show its children in the next row (or enlarge it when chosen). */
  choose(level, node) {
    if (this.path[level] === node) {                   // chosen again: show it full-size
      this.onChoose(node.entry);
      this.onLarge(node.entry);
      return Promise.resolve();
    }
    this.path = this.path.slice(0, level);
    this.path[level] = node;
    for (const c of this.rows[level].children) {
      c.classList.toggle("dg-chosen", c.dataset.entry === node.entry);
    }
    this.onChoose(node.entry);
    if (level + 1 < this.rows.length) return this._fill(level + 1, node.children || []);
    return Promise.resolve();
  }
}

function depth(nodes) {
  return nodes && nodes.length ? 1 + Math.max(...nodes.map((n) => depth(n.children))) : 0;
}
