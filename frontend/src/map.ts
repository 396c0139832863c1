// The plan on a Leaflet map: area, obstacles, cells coloured by the instant they are first
// explored (viridis; grey while unexplored at the chosen instant), each robot's path (its own
// colour and dash pattern) and its position at the chosen instant (a labelled marker).
// In the local frame the map uses CRS.Simple with metres (x east, y north); in lon/lat
// (a georeferenced plan with a basemap configured) the usual Web Mercator with tiles.
import L from "leaflet";
import "leaflet/dist/leaflet.css";
import { OBSTACLE, UNEXPLORED, seriesStyle, viridis } from "./palette";
import type { PlanMap, Position } from "./types";

export interface Basemap {
  url: string;
  attribution: string;
}

export function basemapSetting(): Basemap | null {
  const meta = document.querySelector<HTMLMetaElement>('meta[name="sarplan-basemap"]');
  const url = meta?.content ?? "";
  return url ? { url, attribution: meta?.dataset.attribution ?? "" } : null;
}

/** A Leaflet map in the local frame (metres) or lon/lat. */
export function makeMap(container: HTMLElement, frame: "local" | "lonlat", basemap: Basemap | null): L.Map {
  const map = L.map(container, {
    crs: frame === "local" ? L.CRS.Simple : L.CRS.EPSG3857,
    minZoom: frame === "local" ? -8 : 1,
    maxZoom: frame === "local" ? 8 : 20,
    zoomSnap: 0.25,
    attributionControl: frame === "lonlat",
    keyboard: true,
  });
  if (frame === "lonlat" && basemap) L.tileLayer(basemap.url, { attribution: basemap.attribution, maxZoom: 20 }).addTo(map);
  return map;
}

export function latLng(frame: "local" | "lonlat", p: Position): L.LatLng {
  return frame === "local" ? L.latLng(p[1], p[0]) : L.latLng(p[1], p[0]);
}

/** A cell's four corners in the map's frame (a georeferenced grid has its own corners). */
export function cellCorners(doc: PlanMap, c: number, r: number): Position[] {
  const s = doc.cell_size_m;
  const cols = doc.cols + 1;
  return doc.corners
    ? [doc.corners[r * cols + c], doc.corners[r * cols + c + 1], doc.corners[(r + 1) * cols + c + 1], doc.corners[(r + 1) * cols + c]]
    : [[c * s, r * s], [(c + 1) * s, r * s], [(c + 1) * s, (r + 1) * s], [c * s, (r + 1) * s]];
}

/** The area's outline and the obstacles, drawn on `map` (SVG, not interactive). */
export function drawArea(map: L.Map, doc: PlanMap): void {
  const at = (p: Position) => latLng(doc.frame, p);
  const svg = L.svg();
  for (const polygon of doc.obstacles) {
    L.polygon(polygon.map((ring) => ring.map(at)), { color: "#000", weight: 1, fillColor: OBSTACLE, fillOpacity: 0.9, renderer: svg, className: "obstacle", interactive: false }).addTo(map);
  }
  for (const polygon of doc.area) {
    L.polygon(polygon.map((ring) => ring.map(at)), { color: "#000", weight: 2, fill: false, renderer: svg, className: "area-outline", interactive: false }).addTo(map);
  }
}

/** The start and launch points, labelled. */
export function drawSites(map: L.Map, doc: PlanMap): void {
  for (const site of doc.sites) {
    const label = document.createElement("span");
    label.className = "site-marker";
    label.textContent = site.kind === "start" ? "Start" : site.name ?? "Launch";
    L.marker(latLng(doc.frame, site.position), { icon: L.divIcon({ html: label, className: "site-icon", iconSize: undefined, iconAnchor: [0, 28] }), keyboard: false, interactive: false }).addTo(map);
  }
}

export function robotIcon(id: number, colour: string, marker: string, note = ""): L.DivIcon {
  const html = document.createElement("span");
  html.className = "robot-marker";
  html.style.borderColor = colour;
  html.textContent = `${marker}${id}${note}`;
  return L.divIcon({ html, className: `robot-icon robot-icon-${id}`, iconSize: note ? undefined : [34, 20], iconAnchor: [17, 10] });
}

export class PlanMapView {
  readonly map: L.Map;
  private cells: { layer: L.Polygon; first: number | null }[] = [];
  private robots: { marker: L.Marker; positions: Position[] }[] = [];
  private instants: number;

  /** `styleOf` gives a robot its colour, dash and marker (default: by its place in the plan). */
  constructor(container: HTMLElement, private doc: PlanMap, basemap: Basemap | null, styleOf: (robotId: number, i: number) => ReturnType<typeof seriesStyle> = (_id, i) => seriesStyle(i)) {
    const frame = doc.frame;
    this.instants = doc.instants;
    this.map = makeMap(container, frame, basemap);
    const at = (p: Position) => latLng(frame, p);
    // The view first: a renderer added to a map without one has no pixel bounds.
    this.map.fitBounds(L.latLngBounds(doc.area.flat(2).map(at)).pad(0.05));
    const cellRenderer = L.canvas({ padding: 0.2 });
    for (const [c, r, first] of doc.cells) {
      const layer = L.polygon(cellCorners(doc, c, r).map(at), { renderer: cellRenderer, weight: 0.5, color: "#ffffff", fillOpacity: 0.85, interactive: false });
      layer.addTo(this.map);
      this.cells.push({ layer, first });
    }
    drawArea(this.map, doc);
    const svg = L.svg();
    drawSites(this.map, doc);
    doc.robots.forEach((robot, i) => {
      const style = styleOf(robot.robot_id, i);
      L.polyline(robot.positions.map(at), {
        color: style.colour,
        weight: 3,
        dashArray: style.dash.length ? style.dash.join(" ") : undefined,
        renderer: svg,
        className: `robot-path robot-path-${robot.robot_id}`,
        interactive: false,
      }).addTo(this.map);
    });
    doc.robots.forEach((robot, i) => {
      const style = styleOf(robot.robot_id, i);
      const marker = L.marker(at(robot.positions[0]), { icon: robotIcon(robot.robot_id, style.colour, style.marker), keyboard: false, title: `Robot ${robot.robot_id}` });
      marker.addTo(this.map);
      this.robots.push({ marker, positions: robot.positions });
    });
    this.setInstant(doc.instants);
  }

  /** Robots at instant `instant` (1-based) and cells explored by then. */
  setInstant(instant: number): void {
    const span = Math.max(1, this.instants - 1);
    for (const cell of this.cells) {
      const explored = cell.first !== null && cell.first <= instant;
      cell.layer.setStyle({ fillColor: explored ? viridis(((cell.first as number) - 1) / span) : UNEXPLORED });
    }
    for (const robot of this.robots) {
      const p = robot.positions[Math.min(instant, robot.positions.length) - 1];
      robot.marker.setLatLng(latLng(this.doc.frame, p));
    }
  }

  remove(): void {
    this.map.remove();
  }
}
