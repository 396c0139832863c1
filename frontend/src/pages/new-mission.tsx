// A new mission: draw the area, obstacles and start or launch points on the map (or type them),
// choose the profile or a mix, ERR, TRT, TFS, cell size and speed; or paste a scenario JSON.
// The service validates; each error it names by JSON pointer is shown beside that field.
import { useEffect, useRef, useState } from "preact/hooks";
import { getJson, send } from "../api";
import { DrawMap, type Drawing, type Tool } from "../draw";
import { go } from "../router";
import { Errors, Field, ProblemBox, fieldId } from "../ui";
import type { EnergyHorizon, Mission, Position, ProfileDoc } from "../types";

interface MixRow {
  profile: string;
  available: string;
  cost: string;
}

/** The scenario's energy_horizon values, as the form offers them (the plan's summary names them
 * with ENERGY_HORIZON_WORDS). */
const ENERGY_HORIZONS: [EnergyHorizon, string][] = [
  ["trt", "To TRT (paper)"],
  ["completion", "To completion (recalled)"],
  ["last_move", "To each robot's last move"],
];

const METRES_PER_DEGREE_LAT = 110_574;

/** Local metres around `origin` as lon/lat (a local tangent-plane approximation: the service
 * projects the polygon again in its own frame, so the drawing is what it plans, to well under a
 * cell for areas of a few kilometres). */
function toLonLat(p: Position, origin: { lon: number; lat: number }): Position {
  const perLon = 111_320 * Math.cos((origin.lat * Math.PI) / 180);
  return [Number((origin.lon + p[0] / perLon).toFixed(7)), Number((origin.lat + p[1] / METRES_PER_DEGREE_LAT).toFixed(7))];
}

const TOOLS: [Tool, string][] = [
  ["area-rect", "Area: rectangle"],
  ["area-polygon", "Area: polygon"],
  ["obstacle", "Obstacle"],
  ["start", "Start"],
  ["launch", "Launch point"],
];
const TOOL_HELP: Record<Tool, string> = {
  none: "Choose a tool to draw on the map, or type the numbers in the form.",
  "area-rect": "Click two opposite corners of the area.",
  "area-polygon": "Click each corner of the area, then press Finish polygon.",
  obstacle: "Click two opposite corners of the obstacle.",
  start: "Click where every robot starts.",
  launch: "Click where robots are unloaded (one click per launch point).",
};

export function NewMissionPage() {
  const [mode, setMode] = useState<"form" | "json">("form");
  const [profiles, setProfiles] = useState<ProfileDoc[]>([]);
  const [name, setName] = useState("search area");
  const [areaKind, setAreaKind] = useState<"rectangle" | "polygon">("rectangle");
  const [width, setWidth] = useState("50");
  const [height, setHeight] = useState("50");
  const [polygon, setPolygon] = useState<Position[]>([]);
  const [originLon, setOriginLon] = useState("");
  const [originLat, setOriginLat] = useState("");
  const [obstacles, setObstacles] = useState<{ x: number; y: number; w: number; h: number }[]>([]);
  const [startMode, setStartMode] = useState<"default" | "start" | "launch">("default");
  const [start, setStart] = useState<Position | null>(null);
  const [launch, setLaunch] = useState<{ name: string; x: number; y: number; max: string }[]>([]);
  const [fleetKind, setFleetKind] = useState<"profile" | "mix">("profile");
  const [profile, setProfile] = useState("wheeled");
  const [available, setAvailable] = useState("10");
  const [mix, setMix] = useState<MixRow[]>([{ profile: "wheeled", available: "6", cost: "1" }, { profile: "quadruped", available: "3", cost: "4" }]);
  const [objective, setObjective] = useState<"robots" | "cost">("robots");
  const [err, setErr] = useState("70");
  const [trt, setTrt] = useState("90");
  const [cellSize, setCellSize] = useState("10");
  const [speed, setSpeed] = useState("1");
  const [connectivity, setConnectivity] = useState("8");
  const [energyHorizon, setEnergyHorizon] = useState<EnergyHorizon>("trt");
  const [json, setJson] = useState("");
  const [tool, setTool] = useState<Tool>("none");
  const [errors, setErrors] = useState(new Errors());
  const [busy, setBusy] = useState(false);
  const mapEl = useRef<HTMLDivElement>(null);
  const draw = useRef<DrawMap | null>(null);
  const fitted = useRef(false);

  useEffect(() => {
    getJson<ProfileDoc[]>("/profiles").then(setProfiles, (e) => setErrors(Errors.of(e)));
  }, []);

  const origin = originLon !== "" && originLat !== "" ? { lon: Number(originLon), lat: Number(originLat) } : null;
  const polygonBox = polygon.reduce((b, p) => [Math.max(b[0], p[0]), Math.max(b[1], p[1])], [0, 0]);
  const drawing: Drawing = {
    areaKind,
    width: areaKind === "rectangle" ? Number(width) || 0 : polygonBox[0],
    height: areaKind === "rectangle" ? Number(height) || 0 : polygonBox[1],
    polygon,
    obstacles,
    start: startMode === "start" ? start : null,
    launch: startMode === "launch" ? launch : [],
    cellSize: Number(cellSize) || 0,
  };

  useEffect(() => {
    if (mode !== "form") return;
    const map = new DrawMap(
      mapEl.current!,
      (t, a, b) => {
        const [x0, y0, x1, y1] = [Math.min(a[0], b[0]), Math.min(a[1], b[1]), Math.max(a[0], b[0]), Math.max(a[1], b[1])];
        if (t === "area-rect") {
          // The area's south-west corner is the local origin: keep the drawn size.
          setAreaKind("rectangle");
          setWidth(String(Math.round((x1 - x0) * 10) / 10));
          setHeight(String(Math.round((y1 - y0) * 10) / 10));
          fitted.current = false;
        } else setObstacles((o) => [...o, { x: x0, y: y0, w: Math.round((x1 - x0) * 10) / 10, h: Math.round((y1 - y0) * 10) / 10 }]);
      },
      (t, p) => {
        if (t === "start") {
          setStartMode("start");
          setStart(p);
        } else {
          setStartMode("launch");
          setLaunch((l) => [...l, { name: `launch point ${l.length + 1}`, x: p[0], y: p[1], max: "" }]);
        }
      },
      (vertices) => {
        setAreaKind("polygon");
        setPolygon(vertices);
      },
    );
    draw.current = map;
    fitted.current = false;
    return () => {
      map.remove();
      draw.current = null;
    };
  }, [mode]);
  useEffect(() => {
    draw.current?.setTool(tool);
  }, [tool]);
  useEffect(() => {
    draw.current?.render(drawing, !fitted.current);
    fitted.current = true;
  });

  const scenario = (): Record<string, unknown> => {
    const s: Record<string, unknown> = { name, cell_size_m: Number(cellSize), speed_mps: Number(speed), exploration_rate: Number(err) / 100, target_response_time_s: Number(trt), connectivity: Number(connectivity), energy_horizon: energyHorizon };
    // The service's local frame has its origin at the area's south-west corner: for a polygon,
    // that of its bounding box, so the drawing's obstacles and points move with it.
    let [dx, dy] = [0, 0];
    if (areaKind === "rectangle") s.area = { width_m: Number(width), height_m: Number(height), ...(origin ? { origin } : {}) };
    else {
      if (polygon.length) [dx, dy] = [Math.min(...polygon.map((p) => p[0])), Math.min(...polygon.map((p) => p[1]))];
      const o = origin ?? { lon: 0, lat: 0 };
      const ring = polygon.map((p) => toLonLat(p, o));
      if (ring.length) ring.push(ring[0]);
      s.area = { polygon: { type: "Polygon", coordinates: [ring] } };
    }
    const x = (v: number) => Number((v - dx).toFixed(3));
    const y = (v: number) => Number((v - dy).toFixed(3));
    if (obstacles.length) s.obstacles = obstacles.map((o) => ({ x_m: x(o.x), y_m: y(o.y), width_m: o.w, height_m: o.h }));
    if (startMode === "start" && start) s.start = { x_m: x(start[0]), y_m: y(start[1]) };
    if (startMode === "launch" && launch.length) s.launch_points = launch.map((l) => ({ name: l.name, x_m: x(l.x), y_m: y(l.y), ...(l.max ? { max_robots: Number(l.max) } : {}) }));
    s.fleet = fleetKind === "profile" ? { profile, available: Number(available) } : { mix: mix.map((m) => ({ profile: m.profile, available: Number(m.available), cost: Number(m.cost) })), objective };
    return s;
  };

  const submit = async (e: Event) => {
    e.preventDefault();
    let body: unknown;
    if (mode === "json") {
      try {
        body = JSON.parse(json);
      } catch (x) {
        setErrors(new Errors([], `The scenario is not valid JSON: ${x instanceof Error ? x.message : x}`));
        return;
      }
    } else {
      if (areaKind === "polygon" && polygon.length < 3) {
        setErrors(new Errors([{ pointer: "/area/polygon", detail: "draw at least three corners" }]));
        return;
      }
      body = scenario();
    }
    setBusy(true);
    try {
      const mission = await send<Mission>("POST", "/missions", body, { "Idempotency-Key": crypto.randomUUID() });
      go(`#/missions/${mission.id}`);
    } catch (x) {
      setErrors(Errors.of(x));
    } finally {
      setBusy(false);
    }
  };

  const num = (pointer: string, label: string, value: string, set: (v: string) => void, attrs: Record<string, unknown> = {}, hint?: string) => (
    <Field label={label} pointer={pointer} errors={errors} hint={hint}>
      <input id={fieldId(pointer)} type="number" step="any" value={value} onInput={(e) => set(e.currentTarget.value)} aria-invalid={errors.forPointer(pointer) ? true : undefined} aria-describedby={errors.forPointer(pointer) ? fieldId(pointer) + "-error" : undefined} {...attrs} />
    </Field>
  );
  const claimed = ["/name", "/area", "/cell_size_m", "/speed_mps", "/exploration_rate", "/target_response_time_s", "/fleet", "/obstacles", "/start", "/launch_points", "/connectivity", "/energy_horizon"];
  const profileOptions = profiles.length ? profiles.map((p) => p.name) : ["wheeled", "quadruped"];

  return (
    <section>
      <div class="page-head">
        <h1>New mission</h1>
        <div class="segmented" role="group" aria-label="How to give the scenario">
          <button type="button" aria-pressed={mode === "form"} onClick={() => setMode("form")}>Draw and fill in</button>
          <button
            type="button"
            aria-pressed={mode === "json"}
            onClick={() => {
              if (!json) setJson(JSON.stringify(scenario(), null, 2));
              setMode("json");
            }}
          >
            Paste scenario JSON
          </button>
        </div>
      </div>
      <form onSubmit={submit} class={"new-mission " + mode} noValidate>
        {mode === "json" ? (
          <div class="json-mode">
            <Field label="Scenario (JSON, as POST /missions takes it)" pointer="" errors={new Errors()}>
              <textarea id="scenario-json" rows={24} spellcheck={false} value={json} onInput={(e) => setJson(e.currentTarget.value)} />
            </Field>
            <ProblemBox errors={errors} />
          </div>
        ) : (
          <div class="form-grid">
            <div class="draw-panel">
              <div class="segmented tools" role="group" aria-label="Drawing tool">
                {TOOLS.map(([t, label]) => (
                  <button key={t} type="button" aria-pressed={tool === t} data-tool={t} onClick={() => setTool(tool === t ? "none" : t)}>
                    {label}
                  </button>
                ))}
                {tool === "area-polygon" && (
                  <button type="button" onClick={() => { draw.current?.finishPolygon(); setTool("none"); }}>
                    Finish polygon
                  </button>
                )}
              </div>
              <p class="hint" aria-live="polite">{TOOL_HELP[tool]}</p>
              <div ref={mapEl} class="map draw-map" id="draw-map" role="region" aria-label="Drawing map (local frame, metres)" />
            </div>
            <div class="fields">
              <fieldset>
                <legend>Mission</legend>
                <Field label="Name" pointer="/name" errors={errors}>
                  <input id={fieldId("/name")} value={name} onInput={(e) => setName(e.currentTarget.value)} />
                </Field>
              </fieldset>
              <fieldset>
                <legend>Area</legend>
                <div class="row">
                  <label class="inline"><input type="radio" name="area-kind" checked={areaKind === "rectangle"} onChange={() => setAreaKind("rectangle")} /> rectangle</label>
                  <label class="inline"><input type="radio" name="area-kind" checked={areaKind === "polygon"} onChange={() => setAreaKind("polygon")} /> polygon</label>
                </div>
                {areaKind === "rectangle" ? (
                  <div class="row">
                    {num("/area/width_m", "Width [m]", width, setWidth, { min: 0 })}
                    {num("/area/height_m", "Height [m]", height, setHeight, { min: 0 })}
                  </div>
                ) : (
                  <Field label="Polygon corners [m]" pointer="/area/polygon" errors={errors}>
                    <output id={fieldId("/area/polygon")}>{polygon.length ? polygon.map((p) => `(${p[0]}, ${p[1]})`).join(" ") : "draw it on the map"}</output>
                  </Field>
                )}
                <div class="row">
                  {num("/area/origin/lon", "Origin longitude", originLon, setOriginLon, {}, areaKind === "polygon" ? "south-west reference of the drawing (needed for a polygon)" : "optional: georeferences the plan")}
                  {num("/area/origin/lat", "Origin latitude", originLat, setOriginLat)}
                </div>
                {errors.forPointer("/area", true) && <p class="field-error" role="alert">⚠ {errors.forPointer("/area", true)}</p>}
              </fieldset>
              <fieldset>
                <legend>Obstacles (rectangles, local frame)</legend>
                {obstacles.length === 0 && <p class="hint">None. Use the Obstacle tool or add one.</p>}
                {obstacles.map((o, i) => (
                  <Field key={i} label={`Obstacle ${i + 1}: x, y, width, height [m]`} pointer={`/obstacles/${i}`} errors={errors}>
                    <div class="row compact" id={fieldId(`/obstacles/${i}`)}>
                      {(["x", "y", "w", "h"] as const).map((k) => (
                        <input key={k} type="number" step="any" aria-label={`obstacle ${i + 1} ${k}`} value={o[k]} onInput={(e) => setObstacles(obstacles.map((p, j) => (j === i ? { ...p, [k]: Number(e.currentTarget.value) } : p)))} />
                      ))}
                      <button type="button" onClick={() => setObstacles(obstacles.filter((_, j) => j !== i))}>Remove<span class="sr-only"> obstacle {i + 1}</span></button>
                    </div>
                  </Field>
                ))}
                <button type="button" onClick={() => setObstacles([...obstacles, { x: 0, y: 0, w: Number(cellSize) || 10, h: Number(cellSize) || 10 }])}>Add obstacle</button>
              </fieldset>
              <fieldset>
                <legend>Where robots start</legend>
                <div class="row">
                  <label class="inline"><input type="radio" name="start-mode" checked={startMode === "default"} onChange={() => setStartMode("default")} /> default cell</label>
                  <label class="inline"><input type="radio" name="start-mode" checked={startMode === "start"} onChange={() => { setStartMode("start"); if (!start) setStart([Number(cellSize) / 2, Number(cellSize) / 2]); }} /> one start</label>
                  <label class="inline"><input type="radio" name="start-mode" checked={startMode === "launch"} onChange={() => setStartMode("launch")} /> launch points</label>
                </div>
                {startMode === "start" && start && (
                  <div class="row">
                    {num("/start/x_m", "Start x [m]", String(start[0]), (v) => setStart([Number(v), start[1]]))}
                    {num("/start/y_m", "Start y [m]", String(start[1]), (v) => setStart([start[0], Number(v)]))}
                  </div>
                )}
                {errors.forPointer("/start", true) && <p class="field-error" role="alert">⚠ {errors.forPointer("/start", true)}</p>}
                {startMode === "launch" &&
                  launch.map((l, i) => (
                    <Field key={i} label={`Launch point ${i + 1}: name, x, y [m], most robots`} pointer={`/launch_points/${i}`} errors={errors}>
                      <div class="row compact" id={fieldId(`/launch_points/${i}`)}>
                        <input aria-label={`launch point ${i + 1} name`} value={l.name} onInput={(e) => setLaunch(launch.map((p, j) => (j === i ? { ...p, name: e.currentTarget.value } : p)))} />
                        <input type="number" step="any" aria-label={`launch point ${i + 1} x`} value={l.x} onInput={(e) => setLaunch(launch.map((p, j) => (j === i ? { ...p, x: Number(e.currentTarget.value) } : p)))} />
                        <input type="number" step="any" aria-label={`launch point ${i + 1} y`} value={l.y} onInput={(e) => setLaunch(launch.map((p, j) => (j === i ? { ...p, y: Number(e.currentTarget.value) } : p)))} />
                        <input type="number" min={1} aria-label={`launch point ${i + 1} most robots`} placeholder="any" value={l.max} onInput={(e) => setLaunch(launch.map((p, j) => (j === i ? { ...p, max: e.currentTarget.value } : p)))} />
                        <button type="button" onClick={() => setLaunch(launch.filter((_, j) => j !== i))}>Remove<span class="sr-only"> launch point {i + 1}</span></button>
                      </div>
                    </Field>
                  ))}
                {startMode === "launch" && <button type="button" onClick={() => setLaunch([...launch, { name: `launch point ${launch.length + 1}`, x: Number(cellSize) / 2, y: Number(cellSize) / 2, max: "" }])}>Add launch point</button>}
              </fieldset>
              <fieldset>
                <legend>Fleet</legend>
                <div class="row">
                  <label class="inline"><input type="radio" name="fleet-kind" checked={fleetKind === "profile"} onChange={() => setFleetKind("profile")} /> one profile</label>
                  <label class="inline"><input type="radio" name="fleet-kind" checked={fleetKind === "mix"} onChange={() => setFleetKind("mix")} /> a mix</label>
                </div>
                {fleetKind === "profile" ? (
                  <div class="row">
                    <Field label="Profile" pointer="/fleet/profile" errors={errors}>
                      <select id={fieldId("/fleet/profile")} value={profile} onChange={(e) => setProfile(e.currentTarget.value)}>
                        {profileOptions.map((p) => <option key={p} value={p}>{p}</option>)}
                      </select>
                    </Field>
                    {num("/fleet/available", "Robots available (TFS)", available, setAvailable, { min: 1, step: 1 })}
                  </div>
                ) : (
                  <>
                    {mix.map((m, i) => (
                      <Field key={i} label={`Entry ${i + 1}: profile, available, cost`} pointer={`/fleet/mix/${i}`} errors={errors}>
                        <div class="row compact" id={fieldId(`/fleet/mix/${i}`)}>
                          <select aria-label={`entry ${i + 1} profile`} value={m.profile} onChange={(e) => setMix(mix.map((p, j) => (j === i ? { ...p, profile: e.currentTarget.value } : p)))}>
                            {profileOptions.map((p) => <option key={p} value={p}>{p}</option>)}
                          </select>
                          <input type="number" min={0} aria-label={`entry ${i + 1} available`} value={m.available} onInput={(e) => setMix(mix.map((p, j) => (j === i ? { ...p, available: e.currentTarget.value } : p)))} />
                          <input type="number" step="any" aria-label={`entry ${i + 1} cost`} value={m.cost} onInput={(e) => setMix(mix.map((p, j) => (j === i ? { ...p, cost: e.currentTarget.value } : p)))} />
                          <button type="button" onClick={() => setMix(mix.filter((_, j) => j !== i))}>Remove<span class="sr-only"> entry {i + 1}</span></button>
                        </div>
                      </Field>
                    ))}
                    <button type="button" onClick={() => setMix([...mix, { profile: profileOptions[0], available: "1", cost: "1" }])}>Add entry</button>
                    <Field label="Objective" pointer="/fleet/objective" errors={errors}>
                      <select id={fieldId("/fleet/objective")} value={objective} onChange={(e) => setObjective(e.currentTarget.value as "robots" | "cost")}>
                        <option value="robots">fewest robots, then cost</option>
                        <option value="cost">least cost, then robots</option>
                      </select>
                    </Field>
                  </>
                )}
                {errors.forPointer("/fleet", true) && <p class="field-error" role="alert">⚠ {errors.forPointer("/fleet", true)}</p>}
              </fieldset>
              <fieldset>
                <legend>Targets and motion</legend>
                <div class="row">
                  {num("/exploration_rate", "ERR: explored share [%]", err, setErr, { min: 0, max: 100 })}
                  {num("/target_response_time_s", "TRT: target response time [s]", trt, setTrt, { min: 0 })}
                </div>
                <div class="row">
                  {num("/cell_size_m", "Cell size [m]", cellSize, setCellSize, { min: 0 })}
                  {num("/speed_mps", "Speed [m/s]", speed, setSpeed, { min: 0 })}
                </div>
                <div class="row">
                  <Field label="Moves" pointer="/connectivity" errors={errors}>
                    <select id={fieldId("/connectivity")} value={connectivity} onChange={(e) => setConnectivity(e.currentTarget.value)}>
                      <option value="8">8 (king moves)</option>
                      <option value="4">4 (side moves)</option>
                    </select>
                  </Field>
                  <Field label="Energy horizon" pointer="/energy_horizon" errors={errors} hint="until when each robot draws its fixed power">
                    <select id={fieldId("/energy_horizon")} value={energyHorizon} onChange={(e) => setEnergyHorizon(e.currentTarget.value as EnergyHorizon)} aria-invalid={errors.forPointer("/energy_horizon") ? true : undefined} aria-describedby={errors.forPointer("/energy_horizon") ? fieldId("/energy_horizon") + "-error" : undefined}>
                      {ENERGY_HORIZONS.map(([value, label]) => <option key={value} value={value}>{label}</option>)}
                    </select>
                  </Field>
                </div>
              </fieldset>
              <ProblemBox errors={errors} claimed={claimed} />
            </div>
          </div>
        )}
        <div class="actions">
          <button type="submit" class="primary" id="submit-mission" disabled={busy}>
            Plan this mission
          </button>
        </div>
      </form>
    </section>
  );
}
