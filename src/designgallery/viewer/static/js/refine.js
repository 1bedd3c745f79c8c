// Refine around an entry (paper §4.2–4.3: a second gallery over the neighbourhood of a chosen
// first draft). The pop-up shows the command to paste, `designgallery refine FOLDER ENTRY
// --radius R --n N`, with the folder from the server's api/info; when the server was started
// with --allow-runs and the page's URL carries its token, a "run" button starts that run on
// the server (POST api/refine, X-DG-Token header), polls api/runs/<id> and opens the result.

import { copyText, el } from "./util.js";

let info = null;                                  // api/info, or null (a plain static host)
const token = new URLSearchParams(location.search).get("token");

/** Fetch api/info once (relative: a gallery served under /g/<name>/ asks its own). */
export async function loadInfo() {
  try {
    const r = await fetch("api/info", { cache: "no-store" });
    info = r.ok ? await r.json() : null;
  } catch (_) {
    info = null;
  }
  return info;
}

export function canRun() {
  return Boolean(info && info.runs && token);
}

/** A link to the parent gallery (provenance.parent) when the server serves it, else null. */
export function parentLink(gallery) {
  const link = gallery.provenance && gallery.provenance.parent;
  if (!info || !info.parent || !link) return null;
  const href = info.parent + (token ? `?token=${encodeURIComponent(token)}` : "");
  return el("a", { id: "dg-parent", href, dataset: { entry: link.entry },
    text: `↑ refined from ${link.entry} (±${link.radius})` });
}

/** POSIX shell quoting: plain words as they are, anything else in single quotes. */
export function shellQuote(s) {
  return /^[A-Za-z0-9_@%+=:,./-]+$/.test(s) ? s : "'" + s.replace(/'/g, "'\"'\"'") + "'";
}

export function refineCommand(id, radius = 0.2, n = 64) {
  const folder = info && info.folder ? shellQuote(info.folder) : "GALLERY_FOLDER";
  return `designgallery refine ${folder} ${shellQuote(id)} --radius ${radius} --n ${n}`;
}

async function post(body) {
  const r = await fetch("api/refine", {
    method: "POST",
    headers: { "Content-Type": "application/json", "X-DG-Token": token },
    body: JSON.stringify(body),
  });
  const text = await r.text();
  let doc = null;
  try { doc = JSON.parse(text); } catch (_) { /* a plain-text refusal */ }
  if (!r.ok) throw new Error((doc && doc.error) || text.trim() || `HTTP ${r.status}`);
  return doc;
}

async function poll(id, onProgress) {
  for (;;) {
    const r = await fetch(`api/runs/${encodeURIComponent(id)}`,
      { headers: { "X-DG-Token": token }, cache: "no-store" });
    if (!r.ok) throw new Error(`run ${id}: HTTP ${r.status}`);
    const run = await r.json();
    if (run.state !== "running") return run;
    onProgress(run);
    await new Promise((res) => setTimeout(res, 400));
  }
}

/** The pop-up's refine section for entry `id`. */
export function refineSection(id) {
  const radius = el("input", { type: "number", class: "dg-radius", min: "0.01", max: "1",
    step: "0.05", value: "0.2", title: "±radius, a fraction of each range" });
  const n = el("input", { type: "number", class: "dg-n", min: "2", max: String(info?.max_n || 1024),
    step: "1", value: "64", title: "entries of the new gallery" });
  const cmd = el("code", { class: "dg-refine-cmd", dataset: { entry: id } });
  const cp = el("button", { type: "button", class: "dg-refine-copy", text: "copy command" });
  const run = canRun() ? el("button", { type: "button", class: "dg-refine-run", text: "run" }) : null;
  const status = el("div", { class: "dg-run-status dg-quiet" });
  if (!run && info) {
    status.textContent = info.runs ? "open the URL the server printed (it holds the token) to run this here"
      : "serve with --allow-runs to run this from the page";
  }
  const values = () => [Number(radius.value), Math.round(Number(n.value))];
  const update = () => { cmd.textContent = refineCommand(id, ...values()); };
  radius.addEventListener("input", update);
  n.addEventListener("input", update);
  update();
  cp.addEventListener("click", () => copyText(cmd.textContent).then(() => {
    cp.textContent = "copied";
    setTimeout(() => { cp.textContent = "copy command"; }, 1200);
  }));
  run?.addEventListener("click", async () => {
    const [r, k] = values();
    run.disabled = true;
    status.dataset.state = "running";
    status.textContent = "starting…";
    try {
      const started = await post({ entry: id, radius: r, n: k });
      const done = await poll(started.id, (p) => {
        status.textContent = p.total ? `running: ${p.done} / ${p.total} evaluations` : "running…";
      });
      if (done.state !== "done") throw new Error(done.error || "the run failed");
      status.dataset.state = "done";
      status.textContent = `done: ${done.gallery}; opening…`;
      location.assign(`${done.url}?token=${encodeURIComponent(token)}`);
    } catch (e) {
      status.dataset.state = "error";
      status.textContent = `run failed: ${e.message}`;
      run.disabled = false;
    }
  });
  return el("div", { class: "dg-refine", dataset: { entry: id } },
    el("div", { class: "dg-refine-ctl" },
      el("span", { text: "refine around this entry: " }),
      el("label", {}, "radius ", radius), " ", el("label", {}, "n ", n), " ", cp,
      run ? " " : null, run),
    cmd, status);
}
