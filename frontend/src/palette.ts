// Colours that stay apart for colour-blind readers: Okabe & Ito's palette (as
// app/planner/output/figure_style.py), each series also with its own dash pattern and marker,
// and a sequential ramp (viridis) for "first explored at". Nothing is told by colour alone.

export const OKABE_ITO = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000"];
export const DASHES: number[][] = [[], [8, 4], [2, 3], [8, 3, 2, 3], [12, 4], [4, 4], [1, 2], [10, 2, 2, 2, 2, 2]];
export const MARKERS = ["●", "■", "▲", "◆", "▼", "✚", "★", "⬟"];

export function seriesStyle(i: number): { colour: string; dash: number[]; marker: string } {
  return { colour: OKABE_ITO[i % OKABE_ITO.length], dash: DASHES[i % DASHES.length], marker: MARKERS[i % MARKERS.length] };
}

// Viridis, sampled at 9 stops (matplotlib's colormap data).
const VIRIDIS = ["#440154", "#472d7b", "#3b528b", "#2c728e", "#21918c", "#28ae80", "#5ec962", "#addc30", "#fde725"];

function hex(c: string): number[] {
  return [1, 3, 5].map((i) => parseInt(c.slice(i, i + 2), 16));
}

/** The viridis colour at `t` in [0, 1]. */
export function viridis(t: number): string {
  const x = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
  const i = Math.min(VIRIDIS.length - 2, Math.floor(x));
  const f = x - i;
  const [a, b] = [hex(VIRIDIS[i]), hex(VIRIDIS[i + 1])];
  return "#" + a.map((v, k) => Math.round(v + (b[k] - v) * f).toString(16).padStart(2, "0")).join("");
}

export const UNEXPLORED = "#d9d9d9";
export const OBSTACLE = "#4d4d4d";
