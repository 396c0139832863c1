// One mission: its live status and progress while it plans (its event stream), then its plan: the map with a time
// slider and play button, the explored-% and battery charts, the trial table, downloads of
// every export format; its executions and "Start execution"; cancel, and a replan by hand.
import { useEffect, useRef, useState } from "preact/hooks";
import { exploredChart, batteryChart } from "../charts";
import { basemapSetting, PlanMapView } from "../map";
import { getJson, send, storedKey } from "../api";
import { follow } from "../stream";
import { go } from "../router";
import { useSession } from "../session";
import { seriesStyle, viridis, UNEXPLORED } from "../palette";
import { Errors, Field, ProblemBox, StatusBadge, fieldId, percent, seconds, when } from "../ui";
import { progressText } from "./missions";
import { FINISHED, type EnergyHorizon, type ExecutionSummary, type Infeasibility, type Mission, type Plan, type PlanMap, type RobotPlan, type Trial } from "../types";

function TrialTable(props: { trials: Trial[]; caption: string }) {
  if (props.trials.length === 0) return <p>No trial finished yet.</p>;
  return (
    <div class="table-wrap">
      <table class="trials">
        <caption>{props.caption}</caption>
        <thead>
          <tr>
            <th scope="col">Fleet size</th>
            <th scope="col">Outcome</th>
            <th scope="col">Completion</th>
            <th scope="col">Lower bound [epochs]</th>
            <th scope="col">Solve time</th>
            <th scope="col">Reason</th>
          </tr>
        </thead>
        <tbody>
          {props.trials.map((t, i) => (
            <tr key={i}>
              <td>
                {t.fleet_size}
                {t.composition && <small> ({t.composition.join(" + ")})</small>}
              </td>
              <td>{t.outcome.replace(/_/g, " ")}</td>
              <td>{t.completion_s !== null ? `${seconds(t.completion_s)} (${t.completion_epochs} epochs)` : "–"}</td>
              <td>{t.completion_lower_bound_epochs ?? "–"}</td>
              <td>{seconds(t.solve_time_s)}</td>
              <td class="reason">{t.reason}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

const DOWNLOADS: [string, string, string][] = [
  ["plan", "json", "Plan (JSON)"],
  ["plan.geojson", "geojson", "GeoJSON"],
  ["plan.mf.json", "mf.json", "Moving Features JSON"],
  ["plan.kml", "kml", "KML"],
  ["plan.gpx", "gpx", "GPX"],
  ["plan.csv", "csv", "CSV"],
  ["plan.waypoints.yaml", "waypoints.yaml", "Waypoints (YAML)"],
  ["figures/explored.svg", "explored.svg", "Explored figure (SVG)"],
  ["figures/explored.png", "explored.png", "Explored figure (PNG)"],
  ["figures/battery.svg", "battery.svg", "Battery figure (SVG)"],
  ["figures/battery.png", "battery.png", "Battery figure (PNG)"],
];

function Downloads(props: { id: string }) {
  const [errors, setErrors] = useState<Record<string, string>>({});
  const download = async (path: string, ext: string) => {
    // A plain link would not carry the API key: fetch with it, then save the bytes.
    const key = storedKey();
    const response = await fetch(`/missions/${props.id}/${path}`, { headers: key ? { Authorization: `Bearer ${key}` } : {}, cache: "no-store" });
    if (!response.ok) {
      let detail = response.statusText;
      try {
        detail = (await response.json()).detail ?? detail;
      } catch {
        /* not a problem document */
      }
      setErrors((e) => ({ ...e, [path]: `${response.status}: ${detail}` }));
      return;
    }
    const url = URL.createObjectURL(await response.blob());
    const a = document.createElement("a");
    a.href = url;
    a.download = `${props.id}.${ext}`;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
    setErrors((e) => ({ ...e, [path]: "" }));
  };
  return (
    <ul class="downloads">
      {DOWNLOADS.map(([path, ext, label]) => (
        <li key={path}>
          <button type="button" data-download={path} onClick={() => void download(path, ext)}>
            <span aria-hidden="true">⤓ </span>
            {label}
          </button>
          {errors[path] && <span class="field-error" role="alert"> not available: {errors[path]}</span>}
        </li>
      ))}
    </ul>
  );
}

/** " (wheeled, from gate)": a robot's profile and launch point, when the plan has them. */
function robotNote(r: RobotPlan): string {
  const parts = [r.profile, r.launch_point ? `from ${r.launch_point}` : null].filter((x) => x);
  return parts.length ? ` (${parts.join(", ")})` : "";
}

function Legend(props: { plan: Plan }) {
  const last = props.plan.grid.horizon_s;
  return (
    <div class="legend" aria-label="Map legend">
      <div class="ramp-row">
        <span>first explored at</span>
        <span class="ramp" role="img" aria-label={`colour ramp from 0 s (dark purple) to ${last} s (yellow)`}>
          {Array.from({ length: 12 }, (_, i) => (
            <i key={i} ref={(el) => { if (el) el.style.background = viridis(i / 11); }} />
          ))}
        </span>
        <span>0 s … {seconds(last)}</span>
        <span class="swatch" ref={(el) => { if (el) el.style.background = UNEXPLORED; }} aria-hidden="true" />
        <span>not explored yet</span>
        <span class="swatch obstacle-swatch" aria-hidden="true" />
        <span>obstacle</span>
      </div>
      <ul class="robot-legend">
        {props.plan.robots.map((r, i) => {
          const style = seriesStyle(i);
          return (
            <li key={r.robot_id} data-robot={r.robot_id}>
              <svg width="36" height="10" aria-hidden="true">
                <line x1="0" y1="5" x2="36" y2="5" stroke={style.colour} stroke-width="3" stroke-dasharray={style.dash.join(" ") || undefined} />
              </svg>
              {style.marker} robot {r.robot_id}
              {robotNote(r)}
            </li>
          );
        })}
      </ul>
    </div>
  );
}

function MapPanel(props: { plan: Plan; doc: PlanMap }) {
  const { plan, doc } = props;
  const container = useRef<HTMLDivElement>(null);
  const view = useRef<PlanMapView | null>(null);
  const [instant, setInstant] = useState(doc.instants);
  const [playing, setPlaying] = useState(false);
  useEffect(() => {
    view.current = new PlanMapView(container.current!, doc, basemapSetting());
    return () => view.current?.remove();
  }, [doc]);
  useEffect(() => view.current?.setInstant(instant), [instant]);
  useEffect(() => {
    if (!playing) return;
    const timer = window.setInterval(() => {
      setInstant((i) => {
        if (i >= doc.instants) {
          setPlaying(false);
          return i;
        }
        return i + 1;
      });
    }, 400);
    return () => window.clearInterval(timer);
  }, [playing, doc.instants]);
  const time = doc.times_s[instant - 1] ?? 0;
  const unit = doc.frame === "local" ? "m" : "°";
  const mixed = plan.profiles.length > 1;
  return (
    <div class="map-panel">
      <div class="map" ref={container} id="plan-map" role="region" aria-label={`Map of the plan (${doc.frame === "local" ? "local frame, metres" : "lon/lat"})`} />
      <div class="time-controls">
        <button
          type="button"
          id="play"
          aria-pressed={playing}
          onClick={() => {
            if (!playing && instant >= doc.instants) setInstant(1);
            setPlaying(!playing);
          }}
        >
          {playing ? "❚❚ Pause" : "▶ Play"}
        </button>
        <label for="instant">Instant</label>
        <input id="instant" type="range" min={1} max={doc.instants} step={1} value={instant} onInput={(e) => { setPlaying(false); setInstant(Number(e.currentTarget.value)); }} />
        <output for="instant" id="instant-readout">
          t<sub>{instant}</sub> = {seconds(time)}
        </output>
      </div>
      <Legend plan={plan} />
      <table class="positions">
        <caption>Robots at t<sub>{instant}</sub></caption>
        <thead>
          <tr>
            <th scope="col">Robot</th>
            <th scope="col">Position [{unit}]</th>
            <th scope="col">Battery</th>
          </tr>
        </thead>
        <tbody>
          {doc.robots.map((r, i) => {
            const p = r.positions[Math.min(instant, r.positions.length) - 1];
            const battery = plan.robots[i]?.battery_j[Math.min(instant, plan.robots[i].battery_j.length) - 1];
            return (
              <tr key={r.robot_id} data-robot={r.robot_id}>
                <td>
                  {seriesStyle(i).marker} {r.robot_id}
                  {mixed && r.profile && <small class="robot-profile"> {r.profile}</small>}
                </td>
                <td class="position">{p.map((v) => Number(v.toFixed(doc.frame === "local" ? 1 : 6))).join(", ")}</td>
                <td>{battery !== undefined ? `${(battery / 1000).toFixed(1)} kJ` : "–"}</td>
              </tr>
            );
          })}
        </tbody>
      </table>
    </div>
  );
}

function Charts(props: { plan: Plan }) {
  const explored = useRef<HTMLDivElement>(null);
  const battery = useRef<HTMLDivElement>(null);
  useEffect(() => {
    const a = exploredChart(explored.current!, props.plan);
    const b = batteryChart(battery.current!, props.plan);
    return () => {
      a();
      b();
    };
  }, [props.plan]);
  return (
    <div class="charts">
      <figure>
        <div ref={explored} class="chart" id="chart-explored" />
        <figcaption>Explored % per instant; the dashed line is ERR ({percent(props.plan.exploration_rate)}), the dotted vertical line TRT ({seconds(props.plan.target_response_time_s)}).</figcaption>
      </figure>
      <figure>
        <div ref={battery} class="chart" id="chart-battery" />
        <figcaption>Each robot's battery; dotted lines are each profile's capacity.</figcaption>
      </figure>
    </div>
  );
}

function ReplanForm(props: { mission: Mission; plan: Plan }) {
  const { plan } = props;
  const [elapsed, setElapsed] = useState(String(Math.round(plan.grid.horizon_s / 2)));
  const at = (robot: (typeof plan.robots)[number]) => {
    const e = Number(elapsed);
    let k = 0;
    while (k + 1 < robot.path.length && robot.path[k + 1].time_s <= e) k++;
    return k;
  };
  const [robots, setRobots] = useState(() => plan.robots.map((r) => ({ robot_id: r.robot_id, status: "active", x_m: "", y_m: "", battery_j: "" })));
  const [reinforcements, setReinforcements] = useState(true);
  const [errors, setErrors] = useState(new Errors());
  const [busy, setBusy] = useState(false);
  const fromPlan = () =>
    setRobots(plan.robots.map((r) => {
      const k = at(r);
      return { robot_id: r.robot_id, status: "active", x_m: String(r.path[k].x_m), y_m: String(r.path[k].y_m), battery_j: String(Math.floor(r.battery_j[k])) };
    }));
  useEffect(fromPlan, []);
  const submit = async (e: Event) => {
    e.preventDefault();
    setBusy(true);
    const body = {
      elapsed_s: Number(elapsed),
      robots: robots.map((r) =>
        r.status === "lost" ? { robot_id: r.robot_id, status: "lost" } : { robot_id: r.robot_id, status: "active", x_m: Number(r.x_m), y_m: Number(r.y_m), battery_j: Number(r.battery_j) },
      ),
      reinforcements,
    };
    try {
      const replan = await send<Mission>("POST", `/missions/${props.mission.id}/replans`, body);
      go(`#/missions/${replan.id}`);
    } catch (err) {
      setErrors(Errors.of(err));
    } finally {
      setBusy(false);
    }
  };
  const set = (i: number, key: string, value: string) => setRobots(robots.map((r, k) => (k === i ? { ...r, [key]: value } : r)));
  return (
    <form class="replan" onSubmit={submit}>
      <p>Report the field: when, where each robot is, its battery, or that it is lost. The replan plans the rest of the horizon.</p>
      <Field label="Elapsed since deployment [s]" pointer="/elapsed_s" errors={errors}>
        <input id={fieldId("/elapsed_s")} type="number" min={0} step="any" value={elapsed} onInput={(e) => setElapsed(e.currentTarget.value)} />
      </Field>
      <button type="button" onClick={fromPlan}>Fill positions from the plan at that time</button>
      <div class="table-wrap">
        <table>
          <thead>
            <tr>
              <th scope="col">Robot</th>
              <th scope="col">Status</th>
              <th scope="col">x [m]</th>
              <th scope="col">y [m]</th>
              <th scope="col">Battery [J]</th>
            </tr>
          </thead>
          <tbody>
            {robots.map((r, i) => {
              const pointer = `/robots/${i}`;
              const error = errors.forPointer(pointer);
              return (
                <tr key={r.robot_id} class={error ? "has-error" : ""}>
                  <th scope="row">{r.robot_id}</th>
                  <td>
                    <label class="sr-only" for={`replan-status-${i}`}>Robot {r.robot_id} status</label>
                    <select id={`replan-status-${i}`} value={r.status} onChange={(e) => set(i, "status", e.currentTarget.value)}>
                      <option value="active">active</option>
                      <option value="lost">lost</option>
                    </select>
                  </td>
                  {(["x_m", "y_m", "battery_j"] as const).map((k) => (
                    <td key={k}>
                      <label class="sr-only" for={`replan-${k}-${i}`}>Robot {r.robot_id} {k}</label>
                      <input id={`replan-${k}-${i}`} type="number" step="any" disabled={r.status === "lost"} value={r[k]} onInput={(e) => set(i, k, e.currentTarget.value)} />
                    </td>
                  ))}
                  {error && (
                    <td class="field-error" role="alert">
                      ⚠ {error}
                    </td>
                  )}
                </tr>
              );
            })}
          </tbody>
        </table>
      </div>
      <div class="field checkbox">
        <input id="replan-reinforcements" type="checkbox" checked={reinforcements} onChange={(e) => setReinforcements(e.currentTarget.checked)} />
        <label for="replan-reinforcements">Send reinforcements from the unused fleet if needed</label>
      </div>
      <ProblemBox errors={errors} claimed={["/elapsed_s", "/robots"]} />
      <button type="submit" class="primary" disabled={busy}>
        Replan
      </button>
    </form>
  );
}

/** A plan's energy_horizon in words, shown in its summary when it is not the paper's "trt". */
const ENERGY_HORIZON_WORDS: Record<Exclude<EnergyHorizon, "trt">, string> = {
  completion: "Energy to completion (robots recalled once the target is met)",
  last_move: "Energy to each robot's last move (each powered down after it)",
};

const RESOURCE_WORDS: Record<Infeasibility["binding_resource"], string> = {
  time: "time: more time alone would do",
  energy: "energy: the batteries are short",
  reach: "reach: too few cells are within TRT of where robots start",
};

/** "What would meet the target": the plan's infeasibility, each figure proven or with its bound. */
function InfeasibilityPanel(props: { why: Infeasibility; plan: Plan }) {
  const { why, plan } = props;
  const fleet = `all ${plan.total_fleet_size} robot(s)`;
  let trt: string;
  if (why.no_trt_suffices) trt = `No TRT, however long, meets ERR ${percent(plan.exploration_rate)} with ${fleet} (proven).`;
  else if (why.shortest_trt_s !== null) {
    trt = `${seconds(why.shortest_trt_s)} with ${fleet}`;
    trt += why.shortest_trt_proven
      ? " (proven: the shortest)"
      : ` (found by a plan; no TRT below ${seconds(why.shortest_trt_lower_bound_s)} does, proven)`;
    if (why.shortest_trt_completion_s !== null) trt += `; that plan explores the last required cell at ${seconds(why.shortest_trt_completion_s)}`;
    trt += ".";
  } else {
    trt = `None found${why.trt_search_limit_s ? ` up to ${seconds(why.trt_search_limit_s)}` : ""}`;
    trt += why.shortest_trt_lower_bound_s !== null ? `; no TRT below ${seconds(why.shortest_trt_lower_bound_s)} does (proven).` : ".";
  }
  const err = why.largest_err_proven
    ? `${percent(why.largest_err)} (proven: no more is reachable)`
    : `${percent(why.largest_err)} found by a plan, at most ${percent(why.largest_err_upper_bound)} (proven bound)`;
  return (
    <section class="explain" role="region" aria-labelledby="explain-title">
      <h2 id="explain-title">What would meet the target</h2>
      <p class="hint">
        No fleet of at most {plan.total_fleet_size} robot(s) explores {percent(plan.exploration_rate)} within {seconds(plan.target_response_time_s)}. What would:
      </p>
      <dl>
        <div data-explain="trt">
          <dt>Shortest TRT meeting ERR {percent(plan.exploration_rate)}</dt>
          <dd>{trt}</dd>
        </div>
        <div data-explain="err">
          <dt>Largest ERR within TRT {seconds(plan.target_response_time_s)}</dt>
          <dd>{err}</dd>
        </div>
        <div data-explain="binding">
          <dt>Binding resource</dt>
          <dd>
            <strong>{RESOURCE_WORDS[why.binding_resource]}</strong> ({why.binding_resource_proven ? "proven" : "not proven: the tighter of the energy and time bounds"}). {why.binding_reason}
          </dd>
        </div>
      </dl>
    </section>
  );
}

type Tab = "map" | "charts" | "trials" | "downloads" | "replan";

/** The plan's executions in the field, and "Start execution" (an exercise may run faster). */
function Executions(props: { mission: Mission; plan: Plan }) {
  const { canWrite } = useSession();
  const [list, setList] = useState<ExecutionSummary[] | null>(null);
  const [scale, setScale] = useState("1");
  const [errors, setErrors] = useState(new Errors());
  const [busy, setBusy] = useState(false);
  useEffect(() => {
    getJson<ExecutionSummary[]>(`/missions/${props.mission.id}/executions`).then(setList, (e) => setErrors(Errors.of(e)));
  }, [props.mission.id]);
  const start = async (e: Event) => {
    e.preventDefault();
    setBusy(true);
    try {
      const execution = await send<ExecutionSummary>("POST", `/missions/${props.mission.id}/executions`, { time_scale: Number(scale) });
      go(`#/executions/${execution.id}`);
    } catch (err) {
      setErrors(Errors.of(err));
    } finally {
      setBusy(false);
    }
  };
  const active = list?.find((x) => x.status === "active");
  return (
    <section class="executions" aria-labelledby="executions-title">
      <h2 id="executions-title">In the field</h2>
      {list && list.length > 0 ? (
        <ul class="execution-list">
          {list.map((x) => (
            <li key={x.id} data-execution={x.id}>
              <a href={`#/executions/${x.id}`}>Execution {x.id.slice(0, 8)}</a> · {x.status} · t0 {when(x.started_at)} · {x.report_count} report(s)
              {x.plan_mission_id !== props.mission.id && " · follows a replan"}
            </li>
          ))}
        </ul>
      ) : (
        list && <p>Not executed yet.</p>
      )}
      {canWrite && props.plan.feasible && !active && list && (
        <form class="start-execution" onSubmit={start}>
          <Field label="Time scale (execution seconds per second; 1 in the field, more for an exercise)" pointer="/time_scale" errors={errors}>
            <input id={fieldId("/time_scale")} type="number" min={1} max={1000} step="any" value={scale} onInput={(e) => setScale(e.currentTarget.value)} />
          </Field>
          <button type="submit" class="primary" id="start-execution" disabled={busy}>
            Start execution (deploy now)
          </button>
        </form>
      )}
      <ProblemBox errors={errors} claimed={["/time_scale"]} />
    </section>
  );
}

function PlanView(props: { mission: Mission; plan: Plan; doc: PlanMap }) {
  const { canWrite } = useSession();
  const [tab, setTab] = useState<Tab>("map");
  const tabs: [Tab, string][] = [
    ["map", "Map"],
    ["charts", "Charts"],
    ["trials", "Trials"],
    ["downloads", "Downloads"],
  ];
  if (canWrite) tabs.push(["replan", "Replan"]);
  return (
    <section class="plan">
      <p class="message">{props.plan.message}</p>
      <dl class="summary">
        <div data-summary="status">
          <dt>Status</dt>
          <dd>
            {!props.plan.feasible && <span aria-hidden="true">✖ </span>}
            {props.plan.status.replace(/_/g, " ")}
            {props.plan.optimal ? " (proven optimal)" : ""}
          </dd>
        </div>
        <div data-summary="fleet">
          <dt>Fleet</dt>
          <dd>
            {props.plan.fleet_size !== null
              ? `${props.plan.fleet_size} robot(s)${props.plan.fleet_size_proven_minimal ? ", proven minimal" : ""}`
              : `no fleet of at most ${props.plan.total_fleet_size} meets the target${props.plan.robots.length ? ` (shown: all ${props.plan.robots.length})` : ""}`}
          </dd>
        </div>
        {props.plan.composition && (
          <div data-summary="composition">
            <dt>Composition</dt>
            <dd>
              {props.plan.composition.map((c) => `${c.count} ${c.profile}`).join(" + ")}
              {props.plan.total_cost !== null && props.plan.total_cost !== undefined ? `, cost ${Number(props.plan.total_cost.toFixed(2))}` : ""}
              {props.plan.objective === "cost" ? " (least cost)" : " (fewest robots)"}
            </dd>
          </div>
        )}
        {props.plan.launch_points && (
          <div data-summary="launch-points">
            <dt>Launch points</dt>
            <dd>
              {props.plan.launch_points
                .map((p) => `${p.name}: ${p.robots}${p.max_robots !== null ? ` of at most ${p.max_robots}` : ""} robot(s)`)
                .join("; ")}
            </dd>
          </div>
        )}
        <div><dt>Completion</dt><dd>{seconds(props.plan.completion_s)}</dd></div>
        <div><dt>Explored</dt><dd>{percent(props.plan.explored_fraction)} (ERR {percent(props.plan.exploration_rate)})</dd></div>
        <div><dt>TRT</dt><dd>{seconds(props.plan.target_response_time_s)}</dd></div>
        {props.plan.energy_horizon && props.plan.energy_horizon !== "trt" && (
          <div data-summary="energy-horizon">
            <dt>Energy horizon</dt>
            <dd>{ENERGY_HORIZON_WORDS[props.plan.energy_horizon]}</dd>
          </div>
        )}
        <div><dt>Grid</dt><dd>{props.plan.grid.cols} × {props.plan.grid.rows} cells of {props.plan.grid.cell_size_m} m, {props.plan.grid.free_cells} free</dd></div>
      </dl>
      {props.plan.infeasibility && <InfeasibilityPanel why={props.plan.infeasibility} plan={props.plan} />}
      <Executions mission={props.mission} plan={props.plan} />
      <div class="tabs" role="tablist" aria-label="Plan">
        {tabs.map(([id, label]) => (
          <button key={id} type="button" role="tab" id={`tab-${id}`} aria-selected={tab === id} aria-controls={`panel-${id}`} onClick={() => setTab(id)}>
            {label}
          </button>
        ))}
      </div>
      <div role="tabpanel" id={`panel-${tab}`} aria-labelledby={`tab-${tab}`}>
        {tab === "map" && <MapPanel plan={props.plan} doc={props.doc} />}
        {tab === "charts" && <Charts plan={props.plan} />}
        {tab === "trials" && <TrialTable trials={props.plan.trials} caption="Every fleet size tried, in order" />}
        {tab === "downloads" && <Downloads id={props.mission.id} />}
        {tab === "replan" && <ReplanForm mission={props.mission} plan={props.plan} />}
      </div>
    </section>
  );
}

export function MissionPage(props: { id: string }) {
  const { canWrite } = useSession();
  const [mission, setMission] = useState<Mission | null>(null);
  const [plan, setPlan] = useState<{ plan: Plan; doc: PlanMap } | null>(null);
  const [errors, setErrors] = useState(new Errors());
  // Read once (a missing mission's problem shows), then follow its event stream while it plans.
  const finishedNow = mission !== null && FINISHED.includes(mission.status);
  useEffect(() => {
    getJson<Mission>(`/missions/${props.id}`).then(setMission, (e) => setErrors(Errors.of(e)));
  }, [props.id]);
  useEffect(() => {
    if (mission === null || finishedNow) return;
    return follow(`/missions/${props.id}/events`, {
      onEvent: (e) => {
        if (e.event === "mission") setMission(JSON.parse(e.data) as Mission);
      },
    });
  }, [props.id, mission === null, finishedNow]);
  useEffect(() => {
    if (mission?.status !== "succeeded" || plan) return;
    const basemap = basemapSetting();
    void (async () => {
      try {
        const p = await getJson<Plan>(`/missions/${props.id}/plan`);
        let doc = await getJson<PlanMap>(`/missions/${props.id}/map`);
        if (basemap && doc.georeferenced) doc = await getJson<PlanMap>(`/missions/${props.id}/map?frame=lonlat`);
        setPlan({ plan: p, doc });
      } catch (e) {
        setErrors(Errors.of(e));
      }
    })();
  }, [mission?.status, props.id, plan]);
  const cancel = async () => {
    try {
      setMission(await send<Mission>("POST", `/missions/${props.id}/cancel`));
    } catch (e) {
      setErrors(Errors.of(e));
    }
  };
  if (!mission) return <section><ProblemBox errors={errors} /><p>Loading…</p></section>;
  const finished = FINISHED.includes(mission.status);
  return (
    <section>
      <div class="page-head">
        <h1>{mission.name}</h1>
        <StatusBadge status={mission.status} />
        {canWrite && !finished && mission.status !== "canceling" && (
          <button type="button" id="cancel" onClick={() => void cancel()}>
            Cancel mission
          </button>
        )}
      </div>
      <p class="meta">
        {mission.profile} · created {when(mission.created_at)}
        {mission.parent_id && (
          <>
            {" "}· replan of <a href={`#/missions/${mission.parent_id}`}>its parent</a>
          </>
        )}
        {mission.study_id && (
          <>
            {" "}· point {mission.study_index} of <a href={`#/studies/${mission.study_id}`}>its study</a>
          </>
        )}
      </p>
      <ProblemBox errors={errors} />
      {mission.error && <ProblemBox errors={new Errors(mission.error.errors ?? [], mission.error.detail ?? mission.error.title)} title={mission.error.title} />}
      {!finished && (
        <div class="live" aria-live="polite">
          <p id="progress">{progressText(mission)}</p>
          <TrialTable trials={mission.progress.trials} caption="Trials so far" />
        </div>
      )}
      {plan && <PlanView mission={mission} plan={plan.plan} doc={plan.doc} />}
    </section>
  );
}
