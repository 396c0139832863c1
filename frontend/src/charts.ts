// The charts with uPlot: a plan's explored % per instant with ERR (a dashed line) and TRT (a
// dotted vertical line) marked, each robot's battery over time with each profile's capacity,
// and a study point's coverage curves. Every series has its own dash pattern or a label of its
// own as well as its colour, and a legend.
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { seriesStyle } from "./palette";
import type { Plan, StudyCurve } from "./types";

function sized(container: HTMLElement): { width: number; height: number } {
  return { width: Math.max(280, container.clientWidth - 8), height: 260 };
}

function responsive(chart: uPlot, container: HTMLElement): () => void {
  const observer = new ResizeObserver(() => chart.setSize(sized(container)));
  observer.observe(container);
  return () => {
    observer.disconnect();
    chart.destroy();
  };
}

function verticalLine(x: number, label: string): (u: uPlot) => void {
  return (u) => {
    const ctx = u.ctx;
    const px = u.valToPos(x, "x", true);
    ctx.save();
    ctx.strokeStyle = "#000";
    ctx.setLineDash([3, 4]);
    ctx.lineWidth = 1.5 * devicePixelRatio;
    ctx.beginPath();
    ctx.moveTo(px, u.bbox.top);
    ctx.lineTo(px, u.bbox.top + u.bbox.height);
    ctx.stroke();
    ctx.fillStyle = "#000";
    ctx.font = `${12 * devicePixelRatio}px system-ui, sans-serif`;
    ctx.textAlign = "right";
    ctx.fillText(label, px - 4 * devicePixelRatio, u.bbox.top + 14 * devicePixelRatio);
    ctx.restore();
  };
}

export function exploredChart(container: HTMLElement, plan: Plan): () => void {
  const times = plan.timeline.map((t) => t.time_s);
  const explored = plan.timeline.map((t) => 100 * t.explored_fraction);
  const err = times.map(() => 100 * plan.exploration_rate);
  const trt = plan.target_response_time_s;
  const style = seriesStyle(0);
  const opts: uPlot.Options = {
    ...sized(container),
    title: "Explored % of the free cells",
    scales: { x: { time: false, range: (_u, lo, hi) => [Math.min(lo, 0), Math.max(hi, trt)] }, y: { range: [0, 100] } },
    axes: [{ label: "time since deployment [s]" }, { label: "explored [%]" }],
    series: [
      { label: "time [s]" },
      { label: "explored %", stroke: style.colour, width: 2, points: { show: true, size: 6 } },
      { label: `ERR ${Math.round(100 * plan.exploration_rate)}%`, stroke: "#000", width: 1.5, dash: [8, 4], points: { show: false } },
    ],
    hooks: { draw: [verticalLine(trt, `TRT ${trt} s`)] },
  };
  return responsive(new uPlot(opts, [times, explored, err], container), container);
}

export function batteryChart(container: HTMLElement, plan: Plan): () => void {
  const times = plan.robots[0]?.path.map((p) => p.time_s) ?? plan.timeline.map((t) => t.time_s);
  const series: uPlot.Series[] = [{ label: "time [s]" }];
  const data: (number | null)[][] = [times];
  plan.robots.forEach((robot, i) => {
    const style = seriesStyle(i);
    series.push({ label: `robot ${robot.robot_id}`, stroke: style.colour, width: 2, dash: style.dash, points: { show: false } });
    data.push(times.map((_, k) => (k < robot.battery_j.length ? robot.battery_j[k] / 1000 : null)));
  });
  for (const profile of plan.profiles) {
    series.push({ label: `${profile.name} capacity`, stroke: "#000", width: 1, dash: [2, 4], points: { show: false } });
    data.push(times.map(() => profile.battery_j / 1000));
  }
  const opts: uPlot.Options = {
    ...sized(container),
    title: "Battery of each robot",
    scales: { x: { time: false }, y: { range: (_u, _lo, hi) => [0, hi * 1.05] } },
    axes: [{ label: "time since deployment [s]" }, { label: "battery [kJ]" }],
    series,
  };
  return responsive(new uPlot(opts, data as uPlot.AlignedData, container), container);
}

/** A study point's coverage curves: explored % by epoch for each fleet size of the study's
 * curves, the plan found solid (each labelled at its end with its marker and size, so colour
 * is not alone), the proven upper bound thin and dashed where it is higher, ERR dotted. */
export function studyCurvesChart(container: HTMLElement, curves: StudyCurve[], err: number | null, title: string): () => void {
  const epochs = (curves[0]?.values ?? []).map((v) => v.instant - 1);
  const series: uPlot.Series[] = [{ label: "epoch" }];
  const data: (number | null)[][] = [epochs];
  const ends: { k: number; size: number; style: ReturnType<typeof seriesStyle> }[] = [];
  curves.forEach((curve, i) => {
    const style = seriesStyle(i);
    const robots = `${curve.fleet_size} robot${curve.fleet_size === 1 ? "" : "s"}`;
    series.push({ label: robots, stroke: style.colour, width: 2, points: { show: true, size: 6 } });
    data.push(curve.values.map((v) => v.explored_percent));
    ends.push({ k: data.length - 1, size: curve.fleet_size, style });
    const higher = curve.values.map((v) => v.upper_bound_percent > v.explored_percent + 1e-9);
    if (higher.some(Boolean)) {
      // Only where the bound is higher (and the instants either side, so each stretch is a line).
      const near = (k: number) => higher[k] || higher[k - 1] === true || higher[k + 1] === true;
      series.push({ label: `${robots}: proven bound`, stroke: style.colour, width: 1, dash: [6, 4], points: { show: false } });
      data.push(curve.values.map((v, k) => (near(k) ? v.upper_bound_percent : null)));
    }
  });
  if (err !== null) {
    series.push({ label: `ERR ${Math.round(100 * err)}%`, stroke: "#000", width: 1.5, dash: [2, 3], points: { show: false } });
    data.push(epochs.map(() => 100 * err));
  }
  const label = (u: uPlot) => {
    const ctx = u.ctx;
    ctx.save();
    ctx.font = `600 ${12 * devicePixelRatio}px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    for (const end of ends) {
      const values = u.data[end.k];
      const last = values.length - 1;
      const y = values[last];
      if (last < 0 || y === null || y === undefined) continue;
      ctx.fillStyle = end.style.colour;
      const px = u.valToPos(u.data[0][last], "x", true);
      const py = u.valToPos(y, "y", true);
      ctx.textAlign = "right";
      ctx.fillText(`${end.style.marker} ${end.size}`, px - 6 * devicePixelRatio, py - 10 * devicePixelRatio);
    }
    ctx.restore();
  };
  const opts: uPlot.Options = {
    ...sized(container),
    title,
    scales: { x: { time: false }, y: { range: [0, 100] } },
    // Epochs are whole numbers: ticks at 1, 2, 5, 10, ... epochs apart.
    axes: [{ label: "epoch", incrs: [1, 2, 5, 10, 20, 50, 100, 200, 500, 1000] }, { label: "explored [%]" }],
    series,
    hooks: { draw: [label] },
  };
  return responsive(new uPlot(opts, data as uPlot.AlignedData, container), container);
}

/** An execution's explored % as reported (a step per newly explored cell) against the followed
 * plan's curve, with ERR and TRT marked and a dotted line at "now". `update` redraws it. */
export function liveExploredChart(container: HTMLElement): { update: (plan: Plan, reported: [number, number][], nowS: number) => void; destroy: () => void } {
  let nowS = 0;
  let trt = 0;
  let chart: uPlot | null = null;
  let stop: (() => void) | null = null;
  const build = (plan: Plan) => {
    stop?.();
    trt = plan.target_response_time_s;
    const planned = seriesStyle(0);
    const reported = seriesStyle(1);
    const opts: uPlot.Options = {
      ...sized(container),
      title: "Explored %: reported against the plan",
      scales: { x: { time: false, range: (_u, lo, hi) => [Math.min(lo, 0), Math.max(hi, trt)] }, y: { range: [0, 100] } },
      axes: [{ label: "time since deployment [s]" }, { label: "explored [%]" }],
      series: [
        { label: "time [s]" },
        { label: "planned", stroke: planned.colour, width: 1.5, dash: [6, 4], spanGaps: true, points: { show: false } },
        { label: "reported", stroke: reported.colour, width: 2.5, spanGaps: true, points: { show: false } },
        { label: `ERR ${Math.round(100 * plan.exploration_rate)}%`, stroke: "#000", width: 1, dash: [2, 3], spanGaps: true, points: { show: false } },
      ],
      hooks: { draw: [verticalLine(trt, `TRT ${trt} s`), (u) => verticalLine(nowS, "now")(u)] },
    };
    chart = new uPlot(opts, [[], [], [], []], container);
    stop = responsive(chart, container);
  };
  let shownPlan: Plan | null = null;
  return {
    update(plan, reported, now) {
      nowS = now;
      if (plan !== shownPlan) {
        build(plan);
        shownPlan = plan;
      }
      // One x axis for both curves: the plan's instants and the reported steps, with gaps.
      const xs = [...new Set([...plan.timeline.map((t) => t.time_s), ...reported.map((r) => r[0]), now])].sort((a, b) => a - b);
      const planAt = new Map(plan.timeline.map((t) => [t.time_s, 100 * t.explored_fraction]));
      const reportedAt = new Map(reported.map((r) => [r[0], 100 * r[1]]));
      let last = 0;
      const steps = xs.map((x) => {
        if (x > now) return null;
        last = reportedAt.get(x) ?? last;
        return last;
      });
      chart!.setData([xs, xs.map((x) => planAt.get(x) ?? null), steps, xs.map(() => 100 * plan.exploration_rate)]);
    },
    destroy() {
      stop?.();
    },
  };
}
