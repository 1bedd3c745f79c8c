// Small DOM helpers and the pointer-driven drag-and-drop shared by both interfaces.

export const GALLERY = "gallery/";

/** Create an element: el("div", {class: "x", dataset: {entry: "e1"}}, child, "text"). */
export function el(tag, attrs = {}, ...children) {
  const e = tag === "svg" || attrs.svg
    ? document.createElementNS("http://www.w3.org/2000/svg", tag)
    : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false || k === "svg") continue;
    if (k === "dataset") Object.assign(e.dataset, v);
    else if (k === "style") Object.assign(e.style, v);
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else if (k === "text") e.textContent = v;
    else e.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}

export function svgEl(tag, attrs = {}) {
  return el(tag, { ...attrs, svg: true });
}

/** URL of a media path (relative to the gallery folder). */
export function mediaUrl(path) {
  return path ? GALLERY + path.split("/").map(encodeURIComponent).join("/") : null;
}

/** Best picture of an entry for a role: "thumb", "medium" or "full" with fallbacks. */
export function picture(entry, role) {
  const m = entry.media || {};
  const order = {
    thumb: ["thumb", "medium", "full"],
    medium: ["medium", "thumb", "full"],
    full: ["full", "medium", "thumb"],
  }[role];
  for (const k of order) if (typeof m[k] === "string") return mediaUrl(m[k]);
  return null;
}

export function fmt(v) {
  if (typeof v === "number") {
    if (Number.isInteger(v)) return String(v);
    const a = Math.abs(v);
    return a !== 0 && (a < 1e-3 || a >= 1e5) ? v.toExponential(3) : String(+v.toPrecision(5));
  }
  return String(v);
}

// ---------------------------------------------------------------- drag and drop
// Pointer events rather than HTML5 drag-and-drop: one code path for mouse, pen and touch,
// and drop targets can be any element carrying [data-drop] with a registered handler.

const dropHandlers = new WeakMap();
let swallowClick = false;
document.addEventListener("click", (ev) => {
  if (swallowClick) { ev.stopPropagation(); ev.preventDefault(); swallowClick = false; }
}, true);

/** Make `target` accept drops: handler(entryId, target) is called on drop. */
export function dropTarget(target, handler, accepts = () => true) {
  target.dataset.drop = "";
  dropHandlers.set(target, { handler, accepts });
}

function targetAt(x, y) {
  let t = document.elementFromPoint(x, y);
  while (t && !(t.dataset && "drop" in t.dataset)) t = t.parentElement;
  return t;
}

/** Let `source` be dragged; entryId() names what is dragged, image() the ghost's picture. */
export function draggable(source, entryId, image) {
  source.addEventListener("pointerdown", (ev) => {
    if (ev.button !== 0) return;
    ev.stopPropagation();
    const x0 = ev.clientX, y0 = ev.clientY;
    let ghost = null, over = null;
    const id = entryId();
    const move = (e) => {
      if (!ghost) {
        if (Math.hypot(e.clientX - x0, e.clientY - y0) < 5) return;
        ghost = el("img", { class: "dg-ghost", src: image(), dataset: { entry: id }, alt: "" });
        document.body.append(ghost);
        document.body.classList.add("dg-dragging");
        try { source.setPointerCapture(ev.pointerId); } catch (_) { /* synthetic events */ }
      }
      ghost.style.left = e.clientX + "px";
      ghost.style.top = e.clientY + "px";
      const t = targetAt(e.clientX, e.clientY);
      const ok = t && dropHandlers.get(t)?.accepts(id, t) ? t : null;
      if (ok !== over) {
        over?.classList.remove("dg-dropover");
        ok?.classList.add("dg-dropover");
        over = ok;
      }
      e.preventDefault();
    };
    const up = (e) => {
      window.removeEventListener("pointermove", move, true);
      window.removeEventListener("pointerup", up, true);
      if (!ghost) return;
      ghost.remove();
      document.body.classList.remove("dg-dragging");
      over?.classList.remove("dg-dropover");
      swallowClick = true;
      setTimeout(() => { swallowClick = false; }, 0);
      if (over) dropHandlers.get(over).handler(id, over);
    };
    window.addEventListener("pointermove", move, true);
    window.addEventListener("pointerup", up, true);
  });
  source.addEventListener("dragstart", (e) => e.preventDefault());
}

/** Hover links: elements with the same data-entry inside `root` light up together. */
export function linkHover(root) {
  const light = (id, on) => {
    for (const e of root.querySelectorAll(`[data-entry="${CSS.escape(id)}"]`)) {
      e.classList.toggle("dg-hl", on);
    }
  };
  root.addEventListener("pointerover", (ev) => {
    const t = ev.target.closest("[data-hover]");
    if (t && t.dataset.entry && !t.contains(ev.relatedTarget)) light(t.dataset.entry, true);
  });
  root.addEventListener("pointerout", (ev) => {
    const t = ev.target.closest("[data-hover]");
    if (t && t.dataset.entry && !t.contains(ev.relatedTarget)) light(t.dataset.entry, false);
  });
}

export function showError(msg) {
  const box = document.getElementById("dg-error");
  box.hidden = false;
  box.textContent = msg;
  console.error(msg);
}

/** Copy text to the clipboard, falling back to execCommand where the page has no permission. */
export async function copyText(text) {
  try {
    await navigator.clipboard.writeText(text);
  } catch (_) {                                    // no clipboard permission: the old way
    const ta = el("textarea", {});
    ta.value = text;
    document.body.append(ta);
    ta.select();
    document.execCommand("copy");
    ta.remove();
  }
}
