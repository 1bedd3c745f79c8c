// Entry point: load gallery/gallery.json (docs/gallery-format.md), show the hierarchy interface
// (fig. 2) or the map interface (fig. 5), the palette when the media are additive lights, the
// convergence trace (fig. 6), the export of the chosen entry's input vector and, in the
// pop-up, the command that refines around it (run from the page with --allow-runs), and the
// view controls: the stage every thumbnail shows (system.stages) and the map's layout.
// Test hooks: window.dg (gallery, palette, view, animator, firstPaint ms), performance marks
// "dg-gallery-parsed" and "dg-first-paint", and data-entry on every element that shows an entry.

import { Animator } from "./anim.js";
import { HierarchyView } from "./hierarchy.js";
import { MapView } from "./map.js";
import { Palette } from "./palette.js";
import { copy, download, large, popup } from "./popup.js";
import { loadInfo, parentLink } from "./refine.js";
import { drawTrace } from "./trace.js";
import { GALLERY, el, linkHover, showError } from "./util.js";

const dg = (window.dg = { ready: null });

function check(doc) {
  const where = "gallery.json";
  if (!doc || typeof doc !== "object") throw new Error(`${where}: not a JSON object`);
  if (!Array.isArray(doc.entries)) throw new Error(`${where}: "entries" must be a list`);
  if (!doc.system || typeof doc.system !== "object") throw new Error(`${where}: "system" missing`);
  const arr = doc.arrangement;
  if (!arr || !["hierarchy", "map"].includes(arr.kind)) {
    throw new Error(`${where}: "arrangement.kind" must be "hierarchy" or "map"`);
  }
  const byId = new Map();
  doc.entries.forEach((e, i) => {
    if (!e || typeof e.id !== "string") {
      throw new Error(`${where}: entries[${i}] has no string "id"`);
    }
    if (byId.has(e.id)) throw new Error(`${where}: entries[${i}]: duplicate id "${e.id}"`);
    byId.set(e.id, e);
  });
  const walk = (nodes, path) => nodes.forEach((n, i) => {
    if (!byId.has(n.entry)) {
      throw new Error(`${where}: arrangement.roots${path}[${i}].entry "${n.entry}" ` +
        "is not an entry id");
    }
    n.children = n.children || [];
    walk(n.children, `${path}[${i}].children`);
  });
  if (arr.kind === "hierarchy") {
    if (!Array.isArray(arr.roots)) throw new Error(`${where}: arrangement.roots must be a list`);
    walk(arr.roots, "");
  } else if (!arr.coords || typeof arr.coords !== "object") {
    throw new Error(`${where}: arrangement.coords must map entry ids to [x, y]`);
  }
  doc.byId = byId;
  return doc;
}

function header(gallery) {
  document.title = `${gallery.title || "Design Gallery"} — designgallery`;
  document.getElementById("dg-title").textContent = gallery.title || "Design Gallery";
  document.getElementById("dg-count").textContent =
    `${gallery.entries.length} entries · ${gallery.system.name || "?"} · ` +
    gallery.arrangement.kind;
  drawTrace(document.getElementById("dg-trace"), gallery.trace);
  const up = parentLink(gallery);
  if (up) document.getElementById("dg-trace").after(up);
  const chosen = document.getElementById("dg-chosen");
  const buttons = ["dg-info", "dg-download", "dg-copy"].map((b) => document.getElementById(b));
  const [info, dl, cp] = buttons;
  info.addEventListener("click", () => dg.chosen && popup(gallery, dg.chosen));
  dl.addEventListener("click", () => dg.chosen && download(gallery, dg.chosen));
  cp.addEventListener("click", () => dg.chosen && copy(gallery, dg.chosen).then(() => {
    cp.textContent = "copied";
    setTimeout(() => { cp.textContent = "copy"; }, 1200);
  }));
  return (id) => {
    dg.chosen = id;
    chosen.dataset.entry = id;
    chosen.textContent = `chosen: ${id}`;
    for (const b of buttons) b.disabled = false;
  };
}

/** The header's "stage" and "layout" selects (only those the gallery has a use for). */
function controls(gallery, view, params) {
  const box = document.getElementById("dg-view-ctl");
  const select = (id, label, options, value, onChange) => {
    const s = el("select", { id }, ...options.map(([v, text]) =>
      el("option", { value: v, text, selected: v === value })));
    s.addEventListener("change", () => {
      box.dataset.busy = "1";
      Promise.resolve(onChange(s.value)).finally(() => { delete box.dataset.busy; });
    });
    box.append(el("label", { class: "dg-quiet" }, `${label} `, s));
  };
  const stages = gallery.system.stages || [];
  if (stages.length) {
    select("dg-stage", "stage", [["", "thumbnail"], ...stages.map((s) => [s, s])], "",
      (v) => view.setStage(v));
  }
  const arr = gallery.arrangement;
  if (arr.kind === "map") {
    select("dg-layout", "layout", [["mds", "MDS map"], ["grid", "grid (no overlap)"]],
      view.layout, (v) => view.setLayout(v));
    const want = params.get("layout");
    if (want) { view.setLayout(want); document.getElementById("dg-layout").value = view.layout; }
  }
}

async function start() {
  const params = new URLSearchParams(location.search);
  const infoP = loadInfo();                              // folder for the refine command
  const resp = await fetch(GALLERY + "gallery.json");    // preloaded by index.html
  if (!resp.ok) throw new Error(`gallery/gallery.json: HTTP ${resp.status}`);
  const gallery = check(await resp.json());
  performance.mark("dg-gallery-parsed");
  dg.info = await infoP;
  dg.gallery = gallery;
  const onChoose = header(gallery);
  const app = document.getElementById("dg-app");
  app.replaceChildren();
  app.dataset.kind = gallery.arrangement.kind;
  linkHover(document.body);
  const onLarge = (id) => large(gallery, id);
  const onPopup = (id) => popup(gallery, id);
  const palette = gallery.system.palette
    ? new Palette(gallery, { onChoose, kind: params.get("composite") || "auto" }) : null;
  dg.palette = palette;
  dg.animator = new Animator();
  const View = gallery.arrangement.kind === "hierarchy" ? HierarchyView : MapView;
  dg.view = new View(gallery, { palette, animator: dg.animator, onChoose, onLarge, onPopup });
  await dg.view.mount(app);
  controls(gallery, dg.view, params);
  await new Promise((r) => requestAnimationFrame(() => r()));
  performance.mark("dg-first-paint");
  dg.firstPaint = performance.now();
  document.body.dataset.ready = "1";
}

dg.ready = start().catch((e) => {
  showError(`Cannot show this gallery: ${e.message}`);
  document.body.dataset.ready = "error";
  throw e;
});
