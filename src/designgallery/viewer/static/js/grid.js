// The map's grid layout computed in the page, for galleries written without arrangement.grid:
// the same algorithm as designgallery.arrangement.assign_grid (Python), so a gallery looks
// the same whether the build stored its grid or not.
//   1. grid shape: among row counts near sqrt(n / aspect), the least
//      empty / n + |log(columns / rows / aspect)| (grid_shape);
//   2. stretch each axis of the positions onto the grid (column 0..C-1 left to right, row
//      0..R-1 from the top, y up on the map);
//   3. the exact minimum-cost assignment of entries to distinct cells, cost the squared
//      distance to the cell centre, by the Hungarian method with potentials (shortest
//      augmenting paths, O(n² m) for n entries and m cells).

export const GRID_ASPECT = 1.5;

/** [columns, rows] of the smallest near-full grid of about `aspect` columns per row. */
export function gridShape(n, aspect = GRID_ASPECT) {
  if (n < 1) return [1, 1];
  const r0 = Math.sqrt(n / aspect);
  let best = null;
  for (let rows = Math.max(1, Math.floor(r0 * 0.8)); rows < Math.ceil(r0 * 1.25) + 2; rows++) {
    const cols = Math.ceil(n / rows);
    const key = (cols * rows - n) / n + Math.abs(Math.log(cols / rows / aspect));
    if (best === null || key < best[0]) best = [key, cols, rows];
  }
  return [best[1], best[2]];
}

/** Minimum-cost assignment of n rows to m ≥ n columns; cost(i, j). Returns col of each row. */
export function assign(n, m, cost) {
  const INF = Infinity;
  const u = new Float64Array(n + 1), v = new Float64Array(m + 1);
  const p = new Int32Array(m + 1), way = new Int32Array(m + 1);
  const minv = new Float64Array(m + 1), used = new Uint8Array(m + 1);
  for (let i = 1; i <= n; i++) {
    p[0] = i;
    let j0 = 0;
    minv.fill(INF);
    used.fill(0);
    do {
      used[j0] = 1;
      const i0 = p[j0];
      let delta = INF, j1 = 0;
      for (let j = 1; j <= m; j++) {
        if (used[j]) continue;
        const cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) { minv[j] = cur; way[j] = j0; }
        if (minv[j] < delta) { delta = minv[j]; j1 = j; }
      }
      for (let j = 0; j <= m; j++) {
        if (used[j]) { u[p[j]] += delta; v[j] -= delta; } else minv[j] -= delta;
      }
      j0 = j1;
    } while (p[j0] !== 0);
    do { const j1 = way[j0]; p[j0] = p[j1]; j0 = j1; } while (j0);
  }
  const out = new Int32Array(n);
  for (let j = 1; j <= m; j++) if (p[j]) out[p[j] - 1] = j - 1;
  return out;
}

/** The arrangement.grid record ({columns, rows, cells: {id: [c, r]}}) of map `coords`. */
export function gridLayout(coords, ids, aspect = GRID_ASPECT) {
  const n = ids.length;
  const [C, R] = gridShape(n, aspect);
  const xs = ids.map((id) => coords[id][0]), ys = ids.map((id) => coords[id][1]);
  const x0 = Math.min(...xs), y0 = Math.min(...ys);
  const sx = Math.max(...xs) - x0 || 1, sy = Math.max(...ys) - y0 || 1;
  const Sx = xs.map((x) => (x - x0) / sx * (C - 1)), Sy = ys.map((y) => (1 - (y - y0) / sy) * (R - 1));
  const col = assign(n, C * R, (i, j) => {
    const dx = Sx[i] - (j % C), dy = Sy[i] - Math.floor(j / C);
    return dx * dx + dy * dy;
  });
  const cells = {};
  ids.forEach((id, i) => { cells[id] = [col[i] % C, Math.floor(col[i] / C)]; });
  return { columns: C, rows: R, cells, source: "viewer" };
}
