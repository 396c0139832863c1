// The plan's charts with uPlot: explored % per instant with ERR (a dashed line) and TRT (a
// dotted vertical line) marked, and each robot's battery over time with each profile's
// capacity. Every series has its own dash pattern as well as its colour, and a legend.
import uPlot from "uplot";
import "uplot/dist/uPlot.min.css";
import { seriesStyle } from "./palette";
import type { Plan } from "./types";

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
