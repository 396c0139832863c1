// One execution, live: the followed plan faint and the as-run trails on the map, each robot's
// last report and its age, its battery against the plan, the explored share against the
// plan's curve, the alerts (acknowledged here), and "Replan from the field", which shows the
// replan beside the plan followed now before it is adopted. Everything comes from the
// execution's event stream (reports, alerts, the execution now); a dropped stream resumes.
import { useEffect, useMemo, useRef, useState } from "preact/hooks";
import { liveExploredChart } from "../charts";
import { ExecutionMapView, noteExplored } from "../live-map";
import { PlanMapView } from "../map";
import type { seriesStyle } from "../palette";
import { getJson, send } from "../api";
import { follow } from "../stream";
import { useSession } from "../session";
import { Errors, ProblemBox, StatusBadge, percent, seconds, when } from "../ui";
import { FINISHED, type Alert, type Execution, type Mission, type Plan, type PlanMap, type Report, type RobotNow } from "../types";

interface Followed {
  missionId: string;
  plan: Plan;
  doc: PlanMap;
}

async function loadPlan(missionId: string): Promise<Followed> {
  const [plan, doc] = await Promise.all([getJson<Plan>(`/missions/${missionId}/plan`), getJson<PlanMap>(`/missions/${missionId}/map`)]);
  return { missionId, plan, doc };
}

function kj(j: number | null | undefined): string {
  return j === null || j === undefined ? "–" : `${(j / 1000).toFixed(1)} kJ`;
}

/** A robot's capacity [J]: its profile's battery in the plan (one profile: that one). */
function capacityOf(plan: Plan, robotId: number): number | null {
  const robot = plan.robots.find((r) => r.robot_id === robotId);
  const profile = plan.profiles.find((p) => p.name === robot?.profile) ?? (plan.profiles.length === 1 ? plan.profiles[0] : undefined);
  return profile?.battery_j ?? null;
}

/** A battery gauge: the charge reported (hatched while a battery alert of the robot stands),
 * with the plan's value for the same time marked on it. */
function Gauge(props: { value: number | null; planned: number | null; capacity: number | null; robotId: number; low: boolean }) {
  const { value, planned, capacity, low } = props;
  if (value === null || !capacity) return <span>–</span>;
  const share = Math.max(0, Math.min(1, value / capacity));
  return (
    <span class="gauge-cell">
      <span
        class={"gauge" + (low ? " gauge-low" : "")}
        role="meter"
        aria-valuemin={0}
        aria-valuemax={capacity}
        aria-valuenow={value}
        aria-label={`Robot ${props.robotId} battery`}
        data-robot={props.robotId}
      >
        <span class="gauge-fill" ref={(el) => { if (el) el.style.width = `${100 * share}%`; }} />
        {planned !== null && <span class="gauge-plan" title="the plan now" ref={(el) => { if (el) el.style.left = `${100 * Math.max(0, Math.min(1, planned / capacity))}%`; }} />}
      </span>
      <span>
        {kj(value)} <small>(plan {kj(planned)})</small>
        {low && <strong> (battery alert)</strong>}
      </span>
    </span>
  );
}

const BATTERY_ALERTS = ["battery_low", "battery_dry"];

function RobotTable(props: { robots: RobotNow[]; plan: Plan; alerts: Alert[]; view: ExecutionMapView | null }) {
  const low = new Set(props.alerts.filter((a) => BATTERY_ALERTS.includes(a.kind)).map((a) => a.robot_id));
  return (
    <div class="table-wrap">
      <table class="robots-now">
        <caption>Each robot now</caption>
        <thead>
          <tr>
            <th scope="col">Robot</th>
            <th scope="col">State</th>
            <th scope="col">Last report</th>
            <th scope="col">Behind the plan</th>
            <th scope="col">Battery (against the plan)</th>
            <th scope="col">At its path's end</th>
          </tr>
        </thead>
        <tbody>
          {props.robots.map((r) => (
            <tr key={r.robot_id} data-robot={r.robot_id} data-state={r.state ?? "none"}>
              <th scope="row">
                {props.view?.styleFor(r.robot_id).marker ?? ""} {r.robot_id}
              </th>
              <td class="state">{r.state === "lost" ? <strong>✖ lost</strong> : r.state ?? "no report yet"}</td>
              <td class="age">{r.last_report_t_s === null ? "–" : `at ${seconds(r.last_report_t_s)}, ${seconds(r.last_report_age_s)} ago`}</td>
              <td>{r.behind_epochs === null ? "–" : `${r.behind_epochs} epoch(s)`}</td>
              <td>
                <Gauge value={r.battery_j} planned={r.battery_planned_j} capacity={capacityOf(props.plan, r.robot_id)} robotId={r.robot_id} low={low.has(r.robot_id)} />
              </td>
              <td>{r.battery_at_path_end_j === null ? "–" : `${kj(r.battery_at_path_end_j)}${r.battery_at_path_end_j < 0 ? " (runs dry)" : ""}`}</td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

function AlertList(props: { alerts: Alert[]; executionId: string; canAck: boolean; onError: (e: unknown) => void }) {
  const [busy, setBusy] = useState<number | null>(null);
  if (props.alerts.length === 0) return <p id="no-alerts">No alert.</p>;
  const ack = async (a: Alert) => {
    setBusy(a.id);
    try {
      await send("POST", `/executions/${props.executionId}/alerts/${a.id}/ack`);
    } catch (e) {
      props.onError(e);
    } finally {
      setBusy(null);
    }
  };
  return (
    <ul class="alerts" aria-live="assertive">
      {[...props.alerts].reverse().map((a) => (
        <li key={a.id} class={"alert" + (a.acknowledged_at ? " acknowledged" : "") + (a.breaks_plan ? " breaks-plan" : "")} data-alert={a.kind} data-robot={a.robot_id ?? ""}>
          <span class="alert-kind">
            <span aria-hidden="true">{a.acknowledged_at ? "✓ " : "⚠ "}</span>
            {a.kind.replace(/_/g, " ")}
          </span>{" "}
          {a.robot_id !== null ? `robot ${a.robot_id}` : "mission"} at {seconds(a.t_s)}: {a.reason}
          {a.breaks_plan && <em> The plan no longer holds.</em>}
          {a.acknowledged_at ? (
            <small> Acknowledged by {a.acknowledged_by} at {when(a.acknowledged_at)}.</small>
          ) : (
            props.canAck && (
              <button type="button" class="ack" disabled={busy === a.id} onClick={() => void ack(a)}>
                Acknowledge
              </button>
            )
          )}
        </li>
      ))}
    </ul>
  );
}

function PlanSummary(props: { title: string; followed: Followed; id: string; styleOf: (robotId: number) => ReturnType<typeof seriesStyle> }) {
  const { plan } = props.followed;
  return (
    <div class="plan-side" id={props.id}>
      <h3>{props.title}</h3>
      <dl class="summary">
        <div><dt>Mission</dt><dd><a href={`#/missions/${props.followed.missionId}`}>{props.followed.missionId.slice(0, 8)}</a></dd></div>
        <div data-summary="fleet"><dt>Fleet</dt><dd>{plan.fleet_size ?? "none"} robot(s)</dd></div>
        <div data-summary="completion"><dt>Completion</dt><dd>{seconds(plan.completion_s)}</dd></div>
        <div data-summary="explored"><dt>Explored</dt><dd>{percent(plan.explored_fraction)} (ERR {percent(plan.exploration_rate)})</dd></div>
        <div><dt>Status</dt><dd>{plan.status.replace(/_/g, " ")}</dd></div>
      </dl>
      <p class="message">{plan.message}</p>
      <MiniMap doc={props.followed.doc} styleOf={props.styleOf} />
    </div>
  );
}

/** A plan on a small map of its own: its paths and the cells coloured by when they are first
 * explored, at its last instant, each robot in the colour the live view gives it. */
function MiniMap(props: { doc: PlanMap; styleOf: (robotId: number) => ReturnType<typeof seriesStyle> }) {
  const container = useRef<HTMLDivElement>(null);
  useEffect(() => {
    const view = new PlanMapView(container.current!, props.doc, null, (id) => props.styleOf(id));
    return () => view.remove();
  }, [props.doc]);
  return <div class="map mini-map" ref={container} role="img" aria-label="The plan's paths and the cells it explores" />;
}

/** Replan from the field: ask for it, follow it while it plans, show it beside the plan
 * followed now, and adopt it (or set it aside). */
function FieldReplan(props: { execution: Execution; followed: Followed; styleOf: (robotId: number) => ReturnType<typeof seriesStyle>; onError: (e: unknown) => void }) {
  const { execution, followed } = props;
  const [replan, setReplan] = useState<Mission | null>(null);
  const [candidate, setCandidate] = useState<Followed | null>(null);
  const [busy, setBusy] = useState(false);
  const [reinforcements, setReinforcements] = useState(true);
  useEffect(() => {
    if (!replan || FINISHED.includes(replan.status)) return;
    return follow(`/missions/${replan.id}/events`, {
      onEvent: (e) => {
        if (e.event === "mission") setReplan(JSON.parse(e.data) as Mission);
      },
    });
  }, [replan?.id, replan && FINISHED.includes(replan.status)]);
  useEffect(() => {
    if (replan?.status !== "succeeded" || candidate?.missionId === replan.id) return;
    void loadPlan(replan.id).then(setCandidate, props.onError);
  }, [replan?.status, replan?.id]);
  const ask = async () => {
    setBusy(true);
    setCandidate(null);
    try {
      setReplan(await send<Mission>("POST", `/missions/${followed.missionId}/replans`, { from_execution: execution.id, reinforcements }));
    } catch (e) {
      props.onError(e);
    } finally {
      setBusy(false);
    }
  };
  const adopt = async () => {
    if (!candidate) return;
    setBusy(true);
    try {
      await send("POST", `/executions/${execution.id}/adopt`, { mission_id: candidate.missionId });
      setReplan(null);
      setCandidate(null);
    } catch (e) {
      props.onError(e);
    } finally {
      setBusy(false);
    }
  };
  return (
    <section class="field-replan" aria-labelledby="field-replan-title">
      <h2 id="field-replan-title">Replan from the field</h2>
      <p class="hint">Plans the rest of the horizon from the latest reports: the time now, each robot active or lost with its cell and battery, and the cells explored so far.</p>
      <div class="field checkbox">
        <input id="field-replan-reinforcements" type="checkbox" checked={reinforcements} onChange={(e) => setReinforcements(e.currentTarget.checked)} />
        <label for="field-replan-reinforcements">Send reinforcements from the unused fleet if needed</label>
      </div>
      <button type="button" id="replan-from-field" class={execution.replan_suggested ? "primary" : ""} disabled={busy || execution.status !== "active" || (replan !== null && !FINISHED.includes(replan.status))} onClick={() => void ask()}>
        Replan from the field
      </button>
      {replan && !candidate && (
        <p id="replan-status" aria-live="polite">
          <StatusBadge status={replan.status} /> {replan.status === "failed" ? replan.error?.detail ?? "the replan failed" : "planning the replan…"}
        </p>
      )}
      {candidate && (
        <div class="compare" id="replan-compare">
          <PlanSummary title="Followed now" followed={followed} id="compare-old" styleOf={props.styleOf} />
          <PlanSummary title="Replan from the field" followed={candidate} id="compare-new" styleOf={props.styleOf} />
          <div class="compare-actions">
            <button type="button" class="primary" id="adopt-replan" disabled={busy || !candidate.plan.feasible} onClick={() => void adopt()}>
              Adopt the replan
            </button>
            <button type="button" id="discard-replan" disabled={busy} onClick={() => { setReplan(null); setCandidate(null); }}>
              Set it aside
            </button>
            {!candidate.plan.feasible && <p class="field-error" role="alert">⚠ The replan has no feasible plan: it cannot be adopted.</p>}
          </div>
        </div>
      )}
    </section>
  );
}

export function ExecutionPage(props: { id: string }) {
  const { canWrite } = useSession();
  const [execution, setExecution] = useState<Execution | null>(null);
  const [followed, setFollowed] = useState<Followed | null>(null);
  const [reports, setReports] = useState<Report[]>([]);
  const [live, setLive] = useState(false);
  const [errors, setErrors] = useState(new Errors());
  const mapBox = useRef<HTMLDivElement>(null);
  const chartBox = useRef<HTMLDivElement>(null);
  const view = useRef<ExecutionMapView | null>(null);
  const chart = useRef<ReturnType<typeof liveExploredChart> | null>(null);
  const drawn = useRef(0);
  const [mapReady, setMapReady] = useState(false);
  const onError = (e: unknown) => setErrors(Errors.of(e));

  // The stream: reports (batched into one state change per chunk), alerts, the execution now.
  useEffect(() => {
    let pending: Report[] = [];
    let flush: number | undefined;
    return follow(`/executions/${props.id}/events`, {
      onState: setLive,
      onRefused: (status) => {
        onError(new Error(`the execution's stream was refused (HTTP ${status})`));
        return status >= 500 || status === 429;
      },
      onEvent: (e) => {
        if (e.event === "report") {
          pending.push(JSON.parse(e.data) as Report);
          if (flush === undefined)
            flush = window.setTimeout(() => {
              const batch = pending;
              pending = [];
              flush = undefined;
              setReports((rs) => rs.concat(batch));
            }, 100);
        } else if (e.event === "execution") setExecution(JSON.parse(e.data) as Execution);
      },
    });
  }, [props.id]);
  // The followed plan: loaded again when a replan is adopted.
  const planId = execution?.plan_mission_id;
  useEffect(() => {
    if (!planId || followed?.missionId === planId) return;
    void loadPlan(planId).then(setFollowed, onError);
  }, [planId]);
  // The map: built with the first plan, its faint paths swapped when another is adopted.
  useEffect(() => {
    if (!followed) return;
    if (!view.current) {
      view.current = new ExecutionMapView(mapBox.current!, followed.doc);
      chart.current = liveExploredChart(chartBox.current!);
      setMapReady(true);
    } else view.current.setPlan(followed.doc);
  }, [followed]);
  useEffect(
    () => () => {
      view.current?.remove();
      chart.current?.destroy();
    },
    [],
  );
  const free = useMemo(() => new Set(followed?.doc.cells.map(([c, r]) => `${c},${r}`) ?? []), [followed?.doc]);
  // Each cell's first report time, kept up with each new batch (not recounted from all reports).
  const first = useRef(new Map<string, number>());
  const [explored, setExplored] = useState(0);
  useEffect(() => {
    if (!view.current || !followed) return;
    const fresh = reports.slice(drawn.current);
    view.current.addReports(fresh, noteExplored(first.current, fresh, free));
    drawn.current = reports.length;
    setExplored(first.current.size);
  }, [reports, followed, free]);
  useEffect(() => {
    if (execution && view.current) view.current.setRobots(execution.now.robots);
  }, [execution, followed]);
  useEffect(() => {
    if (!execution || !followed || !chart.current) return;
    const times = [...first.current.values()].sort((a, b) => a - b);
    const total = followed.plan.grid.free_cells || 1;
    chart.current.update(followed.plan, times.map((t, k) => [t, (k + 1) / total]), execution.now.now_s);
  }, [execution, followed, explored]);

  const end = async () => {
    if (!window.confirm("End this execution? Reports are refused after it.")) return;
    try {
      await send("POST", `/executions/${props.id}/end`);
    } catch (e) {
      onError(e);
    }
  };
  const now = execution?.now;
  const unacknowledged = execution?.alerts.filter((a) => !a.acknowledged_at).length ?? 0;
  return (
    <section class="execution">
      <div class="page-head">
        <h1>Execution {props.id.slice(0, 8)}</h1>
        {execution && (
          <span class={`badge execution-${execution.status}`} data-status={execution.status}>
            <span aria-hidden="true">{execution.status === "active" ? "▶ " : "■ "}</span>
            {execution.status}
          </span>
        )}
        <span class={"stream-state" + (live ? " live" : "")} id="stream-state" aria-live="polite">
          <span aria-hidden="true">{live ? "● " : "○ "}</span>
          {live ? "live" : "reconnecting…"}
        </span>
        {canWrite && execution?.status === "active" && (
          <button type="button" id="end-execution" onClick={() => void end()}>
            End execution
          </button>
        )}
      </div>
      <ProblemBox errors={errors} />
      {!execution || !followed ? (
        <p>Loading…</p>
      ) : (
        <>
          <p class="meta" id="following">
            Following the plan of <a href={`#/missions/${execution.plan_mission_id}`} data-plan={execution.plan_mission_id}>mission {execution.plan_mission_id.slice(0, 8)}</a>
            {execution.adopted.length > 0 && ` (replan ${execution.adopted.length}, adopted at ${seconds(execution.adopted[execution.adopted.length - 1].t_s)})`}
            {" "}· of <a href={`#/missions/${execution.mission_id}`}>its mission</a> · t0 {when(execution.started_at)}
            {execution.time_scale !== 1 && ` · exercise at ${execution.time_scale}× speed`}
          </p>
          {execution.replan_suggested && (
            <div class="problem replan-suggested" role="alert" id="replan-suggested">
              <strong>⚠ Replan suggested:</strong> the plan no longer holds.
              <ul>{execution.replan_reasons.map((r, i) => <li key={i}>{r}</li>)}</ul>
            </div>
          )}
          <dl class="summary" id="execution-summary">
            <div data-summary="now"><dt>Now</dt><dd>{seconds(now!.now_s)} since t0</dd></div>
            <div data-summary="explored"><dt>Explored (reported)</dt><dd>{percent(now!.explored_fraction)} ({now!.explored_cells} cells; the plan: {percent(now!.planned_explored_fraction)})</dd></div>
            <div data-summary="target"><dt>Target</dt><dd>{now!.required_cells} cells by TRT {seconds(now!.target_response_time_s)}{now!.target_met_s !== null ? `, met at ${seconds(now!.target_met_s)}` : ""}</dd></div>
            <div data-summary="projected"><dt>Projected completion</dt><dd>{now!.projected_completion_s === null ? "–" : seconds(now!.projected_completion_s)}{now!.projected_completion_s !== null && now!.projected_completion_s > now!.target_response_time_s ? " (after TRT)" : ""}</dd></div>
            <div data-summary="reports"><dt>Reports</dt><dd>{execution.report_count}</dd></div>
          </dl>
        </>
      )}
      <div class="execution-grid" hidden={!execution || !followed}>
        <div class="live-map-panel">
          <div class="map" ref={mapBox} id="execution-map" role="region" aria-label="Map of the execution (local frame, metres)" />
          <p class="legend hint">Faint dashed lines: the plan followed; solid lines: the trails as reported; rings: where the plan has each robot now; cells coloured by when they were first reported explored (grey: not yet).</p>
        </div>
        <div>
          <h2>Alerts{unacknowledged > 0 && <span class="badge alert-count"> {unacknowledged} new</span>}</h2>
          {execution && <AlertList alerts={execution.alerts} executionId={props.id} canAck={canWrite} onError={onError} />}
        </div>
      </div>
      {execution && followed && <RobotTable robots={execution.now.robots} plan={followed.plan} alerts={execution.alerts} view={mapReady ? view.current : null} />}
      <figure hidden={!execution || !followed}>
        <div ref={chartBox} class="chart" id="chart-live-explored" />
        <figcaption>Explored % as reported (solid) against the followed plan (dashed); ERR dotted; TRT and now as vertical lines.</figcaption>
      </figure>
      {execution && followed && canWrite && mapReady && (
        <FieldReplan execution={execution} followed={followed} styleOf={(id) => view.current!.styleFor(id)} onError={onError} />
      )}
    </section>
  );
}
