// An execution on a Leaflet map (always the plan's local frame, metres: reports carry x_m, y_m):
// the followed plan's paths faint, each robot's as-run trail solid in its own colour and dash
// pattern, a hollow ring where the plan has it now, its marker where it last reported (with
// the age of that report, "lost" when lost), and the cells the reports show explored, coloured
// by when (viridis; grey while unexplored).
import L from "leaflet";
import { cellCorners, drawArea, drawSites, latLng, makeMap, robotIcon } from "./map";
import { UNEXPLORED, seriesStyle, viridis } from "./palette";
import type { PlanMap, Position, Report, RobotNow } from "./types";

function age(s: number | null): string {
  if (s === null) return "";
  return s < 120 ? ` · ${Math.round(s)} s` : ` · ${(s / 60).toFixed(0)} min`;
}

export class ExecutionMapView {
  readonly map: L.Map;
  private cells = new Map<string, L.Polygon>();
  private planned: L.Layer[] = [];
  private trails = new Map<number, L.Polyline>();
  private points = new Map<number, [number, L.LatLng][]>();
  private markers = new Map<number, L.Marker>();
  private rings = new Map<number, L.CircleMarker>();
  private styleOf = new Map<number, number>();
  private readonly svg = L.svg();
  private horizonS: number;

  constructor(container: HTMLElement, doc: PlanMap) {
    this.map = makeMap(container, "local", null);
    const at = (p: Position) => latLng("local", p);
    this.map.fitBounds(L.latLngBounds(doc.area.flat(2).map(at)).pad(0.05));
    const renderer = L.canvas({ padding: 0.2 });
    for (const [c, r] of doc.cells) {
      const layer = L.polygon(cellCorners(doc, c, r).map(at), { renderer, weight: 0.5, color: "#ffffff", fillColor: UNEXPLORED, fillOpacity: 0.85, interactive: false });
      layer.addTo(this.map);
      this.cells.set(`${c},${r}`, layer);
    }
    drawArea(this.map, doc);
    drawSites(this.map, doc);
    this.horizonS = doc.times_s[doc.times_s.length - 1] || 1;
    this.setPlan(doc);
  }

  /** The followed plan's paths, faint (again after a replan is adopted). */
  setPlan(doc: PlanMap): void {
    for (const layer of this.planned) layer.remove();
    this.planned = [];
    this.horizonS = Math.max(this.horizonS, doc.times_s[doc.times_s.length - 1] || 1);
    for (const robot of doc.robots) {
      const style = this.styleFor(robot.robot_id);
      const line = L.polyline(robot.positions.map((p) => latLng("local", p)), {
        color: style.colour,
        weight: 2,
        opacity: 0.35,
        dashArray: "4 4",
        renderer: this.svg,
        className: `planned-path planned-path-${robot.robot_id}`,
        interactive: false,
      });
      line.addTo(this.map);
      this.planned.push(line);
    }
  }

  styleFor(robotId: number): ReturnType<typeof seriesStyle> {
    if (!this.styleOf.has(robotId)) this.styleOf.set(robotId, this.styleOf.size);
    return seriesStyle(this.styleOf.get(robotId)!);
  }

  /** Reports in the order they came: each extends its robot's trail; `firstSeen` are the cells
   * whose first explored time they set. */
  addReports(reports: Report[], firstSeen: Map<string, number>): void {
    const touched = new Set<number>();
    for (const r of reports) {
      let trail = this.trails.get(r.robot_id);
      if (!trail) {
        const style = this.styleFor(r.robot_id);
        trail = L.polyline([], {
          color: style.colour,
          weight: 3,
          dashArray: style.dash.length ? style.dash.join(" ") : undefined,
          renderer: this.svg,
          className: `trail trail-${r.robot_id}`,
          interactive: false,
        }).addTo(this.map);
        this.trails.set(r.robot_id, trail);
        this.points.set(r.robot_id, []);
      }
      // Kept in time order: a late report goes where its time puts it.
      const points = this.points.get(r.robot_id)!;
      let k = points.length;
      while (k > 0 && points[k - 1][0] > r.t_s) k--;
      points.splice(k, 0, [r.t_s, latLng("local", [r.x_m, r.y_m])]);
      touched.add(r.robot_id);
    }
    for (const id of touched) {
      this.trails.get(id)!.setLatLngs(this.points.get(id)!.map((p) => p[1]));
    }
    for (const [key, t] of firstSeen) this.cells.get(key)?.setStyle({ fillColor: viridis(t / this.horizonS) });
  }

  /** Each robot now: its marker where it last reported, a ring where the plan has it. */
  setRobots(robots: RobotNow[]): void {
    for (const robot of robots) {
      const style = this.styleFor(robot.robot_id);
      if (robot.planned) {
        const where = latLng("local", [robot.planned.x_m, robot.planned.y_m]);
        let ring = this.rings.get(robot.robot_id);
        if (!ring) {
          ring = L.circleMarker(where, { radius: 7, color: style.colour, weight: 2, fill: false, renderer: this.svg, className: `planned-now planned-now-${robot.robot_id}`, interactive: false }).addTo(this.map);
          this.rings.set(robot.robot_id, ring);
        } else ring.setLatLng(where);
      } else {
        // Not in the plan followed now (lost before it was adopted, say): no ring.
        this.rings.get(robot.robot_id)?.remove();
        this.rings.delete(robot.robot_id);
      }
      if (!robot.actual) continue;
      const where = latLng("local", [robot.actual.x_m, robot.actual.y_m]);
      const note = robot.state === "lost" ? " ✖ lost" : age(robot.last_report_age_s);
      const icon = robotIcon(robot.robot_id, style.colour, style.marker, note);
      let marker = this.markers.get(robot.robot_id);
      if (!marker) {
        marker = L.marker(where, { icon, keyboard: false, title: `Robot ${robot.robot_id}` }).addTo(this.map);
        this.markers.set(robot.robot_id, marker);
      } else {
        marker.setLatLng(where);
        marker.setIcon(icon);
      }
    }
  }

  remove(): void {
    this.map.remove();
  }
}

/** Note in `first` ("c,r" -> t_s) each cell's first report time from `reports`, as the service
 * counts explored cells: a report's own (tracked) cell and the free cells it lists. Returns the
 * cells whose time this changed (new, or seen earlier by a late report). */
export function noteExplored(first: Map<string, number>, reports: Report[], free: Set<string>): Map<string, number> {
  const changed = new Map<string, number>();
  const see = (key: string, t: number) => {
    const was = first.get(key);
    if (was === undefined || t < was) {
      first.set(key, t);
      changed.set(key, t);
    }
  };
  for (const r of reports) {
    see(`${r.col},${r.row}`, r.t_s);
    for (const [c, rr] of r.explored_cells ?? []) if (free.has(`${c},${rr}`)) see(`${c},${rr}`, r.t_s);
  }
  return changed;
}
