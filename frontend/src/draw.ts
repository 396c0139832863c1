// The New mission map: the area, obstacles, start and launch points drawn in the local frame
// (CRS.Simple, metres, origin at the area's south-west corner), with click tools. Everything
// drawn can also be typed into the form beside it.
import L from "leaflet";
import { OBSTACLE } from "./palette";
import type { Position } from "./types";

export type Tool = "none" | "area-rect" | "area-polygon" | "obstacle" | "start" | "launch";

export interface Drawing {
  areaKind: "rectangle" | "polygon";
  width: number;
  height: number;
  polygon: Position[];
  obstacles: { x: number; y: number; w: number; h: number }[];
  start: Position | null;
  launch: { name: string; x: number; y: number }[];
  cellSize: number;
}

const round = (v: number) => Math.round(v * 10) / 10;
const ll = (p: Position) => L.latLng(p[1], p[0]);

export class DrawMap {
  readonly map: L.Map;
  private layers = L.layerGroup();
  private pending: Position[] = [];
  tool: Tool = "none";

  constructor(container: HTMLElement, private onRect: (tool: Tool, a: Position, b: Position) => void, private onPoint: (tool: Tool, p: Position) => void, private onPolygonVertex: (vertices: Position[]) => void) {
    this.map = L.map(container, { crs: L.CRS.Simple, minZoom: -8, maxZoom: 6, zoomSnap: 0.25, attributionControl: false });
    this.layers.addTo(this.map);
    this.map.on("click", (e: L.LeafletMouseEvent) => this.click([round(e.latlng.lng), round(e.latlng.lat)]));
  }

  setTool(tool: Tool): void {
    this.tool = tool;
    this.pending = [];
    this.map.getContainer().classList.toggle("drawing", tool !== "none");
  }

  private click(p: Position): void {
    if (this.tool === "area-rect" || this.tool === "obstacle") {
      this.pending.push(p);
      if (this.pending.length === 2) {
        this.onRect(this.tool, this.pending[0], this.pending[1]);
        this.pending = [];
      }
    } else if (this.tool === "area-polygon") {
      this.pending.push(p);
      this.onPolygonVertex([...this.pending]);
    } else if (this.tool === "start" || this.tool === "launch") {
      this.onPoint(this.tool, p);
    }
  }

  finishPolygon(): Position[] {
    const done = this.pending;
    this.pending = [];
    return done;
  }

  render(d: Drawing, fit: boolean): void {
    this.layers.clearLayers();
    const bounds = L.latLngBounds([ll([0, 0]), ll([Math.max(d.width, 1), Math.max(d.height, 1)])]);
    if (fit) this.map.fitBounds(bounds.pad(0.15));
    if (d.areaKind === "rectangle") {
      L.rectangle(bounds, { color: "#000", weight: 2, fillColor: "#ffffff", fillOpacity: 0.6, interactive: false, className: "draw-area" }).addTo(this.layers);
      const cols = Math.ceil(d.width / d.cellSize);
      const rows = Math.ceil(d.height / d.cellSize);
      if (d.cellSize > 0 && cols * rows <= 2500) {
        const lines: L.LatLng[][] = [];
        for (let c = 1; c < cols; c++) lines.push([ll([c * d.cellSize, 0]), ll([c * d.cellSize, d.height])]);
        for (let r = 1; r < rows; r++) lines.push([ll([0, r * d.cellSize]), ll([d.width, r * d.cellSize])]);
        L.polyline(lines, { color: "#999", weight: 0.5, interactive: false }).addTo(this.layers);
      }
    } else if (d.polygon.length) {
      L.polygon(d.polygon.map(ll), { color: "#000", weight: 2, fillColor: "#ffffff", fillOpacity: 0.6, interactive: false, className: "draw-area" }).addTo(this.layers);
    }
    for (const p of this.pending) L.circleMarker(ll(p), { radius: 4, color: "#000" }).addTo(this.layers);
    d.obstacles.forEach((o, i) => {
      L.rectangle(L.latLngBounds(ll([o.x, o.y]), ll([o.x + o.w, o.y + o.h])), { color: "#000", weight: 1, fillColor: OBSTACLE, fillOpacity: 0.8, interactive: false, className: "draw-obstacle" })
        .bindTooltip(`obstacle ${i + 1}`, { permanent: true, direction: "center", className: "map-label" })
        .addTo(this.layers);
    });
    const label = (p: Position, text: string) =>
      L.marker(ll(p), { icon: L.divIcon({ html: `<span class="site-marker">${text.replace(/[<&>"]/g, "")}</span>`, className: "site-icon", iconSize: undefined, iconAnchor: [0, 28] }), interactive: false, keyboard: false }).addTo(this.layers);
    if (d.start) label(d.start, "Start");
    d.launch.forEach((p, i) => label([p.x, p.y], p.name || `launch point ${i + 1}`));
  }

  remove(): void {
    this.map.remove();
  }
}
