// The pop-up of fig. 3 (an entry's input parameters by name, the system's picture such as
// transfer functions, detail key/values), the full-size view, and the export of an input vector.

import { refineSection } from "./refine.js";
import { copyText, el, fmt, mediaUrl, picture } from "./util.js";

/** The entry's input as the native vector in space order (a choice → its option index). */
export function inputVector(gallery, entry) {
  return (gallery.system.space || []).map((d) => {
    const v = entry.input[d.name];
    if (d.kind === "choice") {
      const k = d.options.indexOf(v);
      return k >= 0 ? k : v;
    }
    return v;
  });
}

export function exportRecord(gallery, id) {
  const entry = gallery.byId.get(id);
  return {
    gallery: gallery.title || null,
    system: gallery.system.name,
    entry: id,
    input: entry.input,
    vector: inputVector(gallery, entry),
    names: (gallery.system.space || []).map((d) => d.name),
  };
}

export function download(gallery, id) {
  return saveJSON(exportRecord(gallery, id), `${id}.input.json`);
}

/** Offer `obj` as a JSON file download named `name`; returns the text. */
export function saveJSON(obj, name) {
  const text = JSON.stringify(obj, null, 2) + "\n";
  const url = URL.createObjectURL(new Blob([text], { type: "application/json" }));
  const a = el("a", { href: url, download: name });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
  return text;
}

export async function copy(gallery, id) {
  const text = JSON.stringify(exportRecord(gallery, id));
  await copyText(text);
  return text;
}

function closeOnEscape(box) {
  const key = (e) => {
    if (e.key !== "Escape") return;
    box.remove();
    window.removeEventListener("keydown", key);
  };
  window.addEventListener("keydown", key);
}

export function popup(gallery, id) {
  document.getElementById("dg-popup")?.remove();
  const entry = gallery.byId.get(id);
  const dims = new Map((gallery.system.space || []).map((d) => [d.name, d]));
  const rows = Object.entries(entry.input || {}).map(([k, v]) => {
    const d = dims.get(k);
    const range = d ? (d.kind === "choice" ? d.options.join(" | ")
      : `${fmt(d.low)} … ${fmt(d.high)}${d.log ? " (log)" : ""}`) : "";
    return el("tr", { dataset: { param: k } }, el("th", { text: k }),
      el("td", { text: fmt(v) }), el("td", { class: "dg-quiet", text: range }));
  });
  // media.detail is the system's picture (a path); tolerate {path} and, from a render record
  // that skipped make_entries, a dict of key/values
  const m = entry.media || {};
  const md = m.detail;
  const detailPic = typeof md === "string" ? md : md && typeof md.path === "string" ? md.path : null;
  const kv = { ...(md && typeof md === "object" && !md.path ? md : {}), ...(entry.detail || {}) };
  const details = Object.entries(kv).map(([k, v]) =>
    el("tr", { dataset: { detail: k } }, el("th", { text: k }),
      el("td", { text: typeof v === "object" ? JSON.stringify(v) : fmt(v) })));
  const close = el("button", { type: "button", class: "dg-remove", text: "×", title: "close" });
  const dl = el("button", { type: "button", class: "dg-dl", text: "download JSON" });
  const cp = el("button", { type: "button", class: "dg-cp", text: "copy" });
  const box = el("div", { id: "dg-popup", role: "dialog", dataset: { entry: id } },
    el("div", { class: "dg-popup-head" }, el("strong", { text: id }), close),
    el("div", { class: "dg-popup-body" },
      el("img", { class: "dg-popup-full", src: picture(entry, "full"), alt: id,
        dataset: { entry: id } }),
      el("div", {},
        el("table", { class: "dg-params" }, ...rows),
        detailPic
          ? el("img", { class: "dg-detail-img", src: mediaUrl(detailPic), alt: "detail",
            dataset: { entry: id } }) : null,
        details.length ? el("table", { class: "dg-details" }, ...details) : null,
        el("div", { class: "dg-popup-actions" }, dl, " ", cp))),
    refineSection(id));
  close.addEventListener("click", () => box.remove());
  dl.addEventListener("click", () => download(gallery, id));
  cp.addEventListener("click", () => copy(gallery, id).then(() => { cp.textContent = "copied"; }));
  document.body.append(box);
  closeOnEscape(box);
  return box;
}

export function large(gallery, id) {
  document.getElementById("dg-large")?.remove();
  const entry = gallery.byId.get(id);
  const box = el("div", { id: "dg-large", dataset: { entry: id }, title: "click to close" },
    el("img", { src: picture(entry, "full"), alt: id, dataset: { entry: id } }),
    el("div", { class: "dg-caption dg-quiet", text: id }));
  box.addEventListener("click", () => box.remove());
  document.body.append(box);
  closeOnEscape(box);
  return box;
}
