// The light palette of §2.3: images dragged onto slots are added in linear light, each slot
// with an intensity and a colour temperature; the composite is shown full-size and updates live.

import { kelvinToRgb, T_NEUTRAL } from "./colour.js";
import { makeCompositors, MAX_LIGHTS, race } from "./composite.js";
import { loadLinear } from "./linear.js";
import { inputVector, saveJSON } from "./popup.js";
import { dropTarget, el, fmt, picture } from "./util.js";

export class Palette {
  constructor(gallery, { onChoose = () => {}, kind = "auto" } = {}) {
    this.gallery = gallery;
    this.byId = gallery.byId;
    this.onChoose = onChoose;
    this.candidates = makeCompositors(kind);
    this.raced = this.candidates.length > 1 ? 0 : Infinity;   // lights count of the last race
    this.timings = null;
    this.frame = el("div", { class: "dg-composite-frame" });
    this._use(this.candidates[0]);
    this.exposure = 1;
    this.slots = Array.from({ length: MAX_LIGHTS }, () => null);
    this.frames = 0;

    const expo = el("input", { type: "range", id: "dg-exposure", min: "-6", max: "6", step: "0.1",
      value: "0", "aria-label": "exposure (stops)" });
    const expoOut = el("output", { for: "dg-exposure", text: "±0 EV" });
    expo.addEventListener("input", () => {
      this.exposure = 2 ** Number(expo.value);
      expoOut.textContent = `${expo.value >= 0 ? "+" : ""}${Number(expo.value).toFixed(1)} EV`;
      this.render();
    });
    this.slotEls = this.slots.map((_, i) => this._slot(i));
    this.root = el("section", { id: "dg-palette" },
      el("div", { class: "dg-composite-wrap" },
        this.frame,
        el("div", { class: "dg-composite-ctl" },
          el("label", { class: "dg-quiet" }, "exposure ", expo, " ", expoOut),
          this._exportButton())),
      el("div", { class: "dg-pslots" }, el("div", { class: "dg-caption dg-quiet",
        text: "palette: drag images here" }), ...this.slotEls));
    this.render();
  }

  _exportButton() {
    const b = el("button", { type: "button", id: "dg-palette-export", text: "export lighting" });
    b.addEventListener("click", () => saveJSON(this.lighting(), "lighting.json"));
    return b;
  }

  /** The palette as a lighting design: each light's entry, input and slot settings. */
  lighting() {
    const g = this.gallery;
    return {
      gallery: g.title || null,
      system: g.system.name,
      exposure: this.exposure,
      names: (g.system.space || []).map((d) => d.name),
      lights: this.slots.map((s, slot) => s && {
        slot, entry: s.entry, input: this.byId.get(s.entry).input,
        vector: inputVector(g, this.byId.get(s.entry)), intensity: s.intensity, kelvin: s.kelvin,
        rgb: kelvinToRgb(s.kelvin),
      }).filter(Boolean),
    };
  }

  _use(comp) {
    if (this.comp === comp) return;
    if (this.canvas) this.canvas.removeAttribute("id");
    this.comp = comp;
    this.canvas = comp.canvas;
    this.canvas.id = "dg-composite";
    this.canvas.dataset.backend = comp.kind;
    this.canvas.dataset.lights = String(this._key ? this._key.length : 0);
    this.canvas.dataset.frame = String(this.frames || 0);
    this.frame.replaceChildren(this.canvas);
    this._key = null;
  }

  accepts(id) {
    const e = this.byId.get(id);
    return !!(e && e.media && e.media.linear);
  }

  _slot(i) {
    const intensity = el("input", { type: "range", class: "dg-intensity", min: "0", max: "4",
      step: "0.01", value: "1", "aria-label": `intensity of slot ${i + 1}` });
    const kelvin = el("input", { type: "range", class: "dg-kelvin", min: "1700", max: "12000",
      step: "10", value: String(T_NEUTRAL), "aria-label": `colour temperature of slot ${i + 1}` });
    const iOut = el("output", { class: "dg-val", text: "1.00" });
    const kOut = el("output", { class: "dg-val", text: `${T_NEUTRAL} K` });
    const pic = el("div", { class: "dg-pslot-pic" });
    const remove = el("button", { type: "button", class: "dg-remove", title: "remove",
      text: "×" });
    const slot = el("div", { class: "dg-pslot", dataset: { slot: String(i) } },
      pic,
      el("div", { class: "dg-pslot-ctl" },
        el("label", {}, el("span", { text: "intensity" }), intensity, iOut),
        el("label", {}, el("span", { text: "temperature" }), kelvin, kOut)),
      remove);
    intensity.addEventListener("input", () => {
      iOut.textContent = Number(intensity.value).toFixed(2);
      if (this.slots[i]) { this.slots[i].intensity = Number(intensity.value); this.render(); }
    });
    kelvin.addEventListener("input", () => {
      kOut.textContent = `${kelvin.value} K`;
      if (this.slots[i]) { this.slots[i].kelvin = Number(kelvin.value); this.render(); }
    });
    remove.addEventListener("click", () => this.clear(i));
    pic.addEventListener("click", () => this.slots[i] && this.onChoose(this.slots[i].entry));
    dropTarget(slot, (id) => this.put(id, i), (id) => this.accepts(id));
    slot._controls = { intensity, kelvin, iOut, kOut, pic };
    return slot;
  }

  /** Put entry `id` in slot `i` (keeps the slot's controls); resolves once composited. */
  async put(id, i) {
    const entry = this.byId.get(id);
    if (!this.accepts(id)) throw new Error(`entry ${id} has no linear-light media`);
    const s = this.slotEls[i], c = s._controls;
    const state = { entry: id, intensity: Number(c.intensity.value),
      kelvin: Number(c.kelvin.value), light: null };
    this.slots[i] = state;
    s.dataset.entry = id;
    s.dataset.hover = "";
    s.dataset.state = "loading";
    c.pic.replaceChildren(el("img", { src: picture(entry, "thumb"), alt: id, draggable: "false",
      dataset: { entry: id } }));
    try {
      const light = await loadLinear(entry.media.linear);
      if (this.slots[i] !== state) return;          // replaced meanwhile
      const first = this.slots.find((x) => x && x.light);
      if (first && (first.light.width !== light.width || first.light.height !== light.height)) {
        throw new Error(`${id}: ${light.width}×${light.height} differs from the palette's ` +
          `${first.light.width}×${first.light.height}`);
      }
      state.light = light;
      s.dataset.state = "ready";
    } catch (err) {
      s.dataset.state = "error";
      s.title = String(err.message || err);
      this.slots[i] = null;
      console.error(err);
    }
    this.render();
  }

  clear(i) {
    this.slots[i] = null;
    const s = this.slotEls[i];
    delete s.dataset.entry;
    delete s.dataset.hover;
    delete s.dataset.state;
    s._controls.pic.replaceChildren();
    this.render();
  }

  /** Set a slot's intensity and/or temperature as its sliders would. */
  set(i, { intensity, kelvin } = {}) {
    const c = this.slotEls[i]._controls;
    for (const [input, v] of [[c.intensity, intensity], [c.kelvin, kelvin]]) {
      if (v === undefined) continue;
      input.value = String(v);
      input.dispatchEvent(new Event("input"));
    }
  }

  /** The ready slots as compositor input: lights and RGB weights (intensity × temperature). */
  _inputs() {
    const ready = this.slots.filter((s) => s && s.light);
    const w = new Float32Array(Math.max(1, ready.length) * 3);
    ready.forEach((s, k) => {
      const m = kelvinToRgb(s.kelvin);
      for (let c = 0; c < 3; c++) w[3 * k + c] = s.intensity * m[c];
    });
    return { lights: ready.map((s) => s.light), weights: w };
  }

  render() {
    const { lights, weights } = this._inputs();
    // choose the faster back end by measuring both on the real lights: at the first light and
    // again once there are four (cost grows with the number of lights for both)
    if (lights.length && (this.raced === 0 || (this.raced < 4 && lights.length >= 4))) {
      const { best, ms } = race(this.candidates, lights, weights, this.exposure);
      this.raced = lights.length;
      this.timings = { lights: lights.length, ms, chosen: best.kind };
      this._use(best);
    }
    const key = lights.map((l) => l.half);
    if (!this._key || key.length !== this._key.length || key.some((h, k) => h !== this._key[k])) {
      this.comp.setLights(lights);
      this._key = key;
    }
    this.comp.render(weights, this.exposure);
    this.frames++;
    this.canvas.dataset.lights = String(lights.length);
    this.canvas.dataset.frame = String(this.frames);
  }

  describe() {
    return this.slots.map((s) => s && { entry: s.entry, intensity: s.intensity, kelvin: s.kelvin,
      ready: !!s.light, rgb: kelvinToRgb(s.kelvin).map(fmt) });
  }
}
