// The convergence trace of fig. 6: minimum and mean nearest-neighbour distance of the set
// against evaluations, drawn small in the header.

import { fmt, svgEl } from "./util.js";

export function drawTrace(svg, trace) {
  svg.replaceChildren();
  const ev = trace && trace.evaluations;
  if (!ev || !ev.length) { svg.setAttribute("hidden", ""); return; }
  const W = Number(svg.getAttribute("width")), H = Number(svg.getAttribute("height")), m = 3;
  const series = [["min_nn", "dg-trace-min"], ["mean_nn", "dg-trace-mean"]]
    .filter(([k]) => Array.isArray(trace[k]) && trace[k].length === ev.length);
  const all = series.flatMap(([k]) => trace[k]).filter(Number.isFinite);
  const y1 = Math.max(...all), y0 = Math.min(...all);          // the data range: shows the climb
  const x0 = Math.min(...ev), x1 = Math.max(...ev);
  const X = (x) => m + ((x - x0) / (x1 - x0 || 1)) * (W - 2 * m);
  const top = 14;                                   // room for the legend
  const Y = (y) => H - m - ((y - y0) / (y1 - y0 || 1)) * (H - m - top);
  svg.append(svgEl("rect", { x: 0, y: 0, width: W, height: H, class: "dg-trace-bg" }));
  for (const [k, cls] of series) {
    const pts = ev.map((x, i) => `${X(x).toFixed(1)},${Y(trace[k][i]).toFixed(1)}`).join(" ");
    svg.append(svgEl("polyline", { points: pts, class: cls, "data-series": k }));
  }
  const label = svgEl("text", { x: m + 2, y: 11, class: "dg-trace-label",
    "text-anchor": "start" });
  label.textContent = "min / mean NN";
  svg.append(label);
  const last = ev.length - 1;
  const title = svgEl("title", {});
  title.textContent = `after ${ev[last]} evaluations: min NN ${fmt(trace.min_nn?.[last])}, ` +
    `mean NN ${fmt(trace.mean_nn?.[last])}`;
  svg.append(title);
}
