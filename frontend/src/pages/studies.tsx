// Studies: the list (polled with If-None-Match), a new study pasted as JSON (the service's
// errors listed beside it with their JSON pointers into the request), and one study: its
// progress, the table of points (each linking to its mission), the coverage curves of each
// point drawn with uPlot, and the server's figures once every point has finished; cancel.
import { useEffect, useRef, useState } from "preact/hooks";
import { getBlob, poll, send } from "../api";
import { studyCurvesChart } from "../charts";
import { go } from "../router";
import { useSession } from "../session";
import { Errors, Field, ProblemBox, StatusBadge, seconds, when } from "../ui";
import type { Study, StudyPage as StudyList, StudyRow, StudyStatus, StudySummary } from "../types";

const UNFINISHED: StudyStatus[] = ["queued", "running"];

function ProgressBar(props: { study: StudySummary; words?: boolean }) {
  const p = props.study.progress;
  const parts: string[] = [];
  for (const [n, word] of [[p.succeeded, "succeeded"], [p.failed, "failed"], [p.canceled, "canceled"], [p.running, "running"], [p.queued, "queued"]] as const)
    if (n) parts.push(`${n} ${word}`);
  return (
    <span class="study-progress">
      <progress max={p.total} value={p.finished} aria-label={`${p.finished} of ${p.total} points finished`} />
      <span class="done">
        {p.finished} / {p.total}
        {props.words && " points finished"}
      </span>
      {parts.length > 0 && <small>({parts.join(" · ")})</small>}
    </span>
  );
}

function useCancel(onDone: (s: Study) => void, onError: (e: unknown) => void) {
  return async (study: StudySummary) => {
    try {
      onDone(await send<Study>("POST", `/studies/${study.id}/cancel`));
    } catch (e) {
      onError(e);
    }
  };
}

export function StudiesPage() {
  const { canWrite } = useSession();
  const [page, setPage] = useState<StudyList | null>(null);
  const [errors, setErrors] = useState(new Errors());
  useEffect(
    () =>
      poll<StudyList>("/studies?limit=50", (p) => {
        setPage(p);
        setErrors(new Errors());
      }, (e) => setErrors(Errors.of(e)), () => true),
    [],
  );
  const cancel = useCancel(() => undefined, (e) => setErrors(Errors.of(e)));
  return (
    <section>
      <div class="page-head">
        <h1>Studies</h1>
        {canWrite && (
          <a class="button primary" href="#/studies/new" id="new-study">
            New study
          </a>
        )}
      </div>
      <p class="meta">A study plans one scenario at every point of a grid of parameter values; each point is a mission of its own.</p>
      <ProblemBox errors={errors} />
      {page === null ? (
        <p>Loading…</p>
      ) : page.items.length === 0 ? (
        <p>No studies yet.</p>
      ) : (
        <div class="table-wrap">
          <table class="studies">
            <thead>
              <tr>
                <th scope="col">Study</th>
                <th scope="col">Status</th>
                <th scope="col">Points finished</th>
                <th scope="col">Created</th>
                {canWrite && <th scope="col"><span class="sr-only">Actions</span></th>}
              </tr>
            </thead>
            <tbody>
              {page.items.map((s) => (
                <tr key={s.id} data-study={s.id}>
                  <td>
                    <a href={`#/studies/${s.id}`}>{s.name}</a>
                  </td>
                  <td>
                    <StatusBadge status={s.status} />
                  </td>
                  <td class="progress-cell">
                    <ProgressBar study={s} />
                  </td>
                  <td>{when(s.created_at)}</td>
                  {canWrite && (
                    <td>
                      {UNFINISHED.includes(s.status) && (
                        <button type="button" onClick={() => void cancel(s)}>
                          Cancel<span class="sr-only"> {s.name}</span>
                        </button>
                      )}
                    </td>
                  )}
                </tr>
              ))}
            </tbody>
          </table>
        </div>
      )}
    </section>
  );
}

/** A parameter's value as the request gave it: numbers and strings as they are, the rest as JSON. */
function shown(value: unknown): string {
  return typeof value === "string" || typeof value === "number" ? String(value) : JSON.stringify(value);
}

function pointName(study: Study, row: StudyRow): string {
  return `Point ${row.index}: ` + study.parameters.map((p) => `${p} = ${shown(row.parameters[p])}`).join(", ");
}

function PointTable(props: { study: Study }) {
  const { study } = props;
  return (
    <div class="table-wrap">
      <table class="points">
        <caption>Every point, in grid order (the last key of vary fastest)</caption>
        <thead>
          <tr>
            <th scope="col">Point</th>
            {study.parameters.map((p) => (
              <th scope="col" key={p}>
                <code>{p}</code>
              </th>
            ))}
            <th scope="col">Status</th>
            <th scope="col">Fleet size</th>
            <th scope="col">Proven minimal</th>
            <th scope="col">Completion</th>
            <th scope="col">Explored</th>
            <th scope="col">Mission</th>
          </tr>
        </thead>
        <tbody>
          {study.table.map((row) => (
            <tr key={row.index} data-point={row.index}>
              <th scope="row">{row.index}</th>
              {study.parameters.map((p) => (
                <td key={p} data-parameter={p}>
                  {shown(row.parameters[p])}
                </td>
              ))}
              <td>
                <StatusBadge status={row.status} />
                {row.error && <small class="reason"> {row.error.title}: {row.error.detail}</small>}
              </td>
              <td class="fleet-size">{row.fleet_size ?? (row.feasible === false ? "none" : "–")}</td>
              <td class="proven">
                {row.fleet_size_proven_minimal === null || row.fleet_size === null
                  ? "–"
                  : row.fleet_size_proven_minimal
                    ? "✔ proven"
                    : `not proven${row.fleet_size_lower_bound !== null ? ` (≥ ${row.fleet_size_lower_bound})` : ""}`}
              </td>
              <td>{seconds(row.completion_s)}</td>
              <td>{row.explored_percent === null ? "–" : `${row.explored_percent.toFixed(1)} %`}</td>
              <td>
                <a href={`#/missions/${row.mission_id}`}>
                  mission<span class="sr-only"> of point {row.index}</span>
                </a>
              </td>
            </tr>
          ))}
        </tbody>
      </table>
    </div>
  );
}

const MAX_CHARTS = 36;

/** What the chart shows, in words: each size's explored % by the last epoch, and whether the
 * bound is met. */
function curvesText(row: StudyRow): string {
  const parts = (row.curves ?? []).map((c) => {
    const last = c.values[c.values.length - 1];
    const robots = `${c.fleet_size} robot${c.fleet_size === 1 ? "" : "s"}`;
    if (!last) return robots;
    const bound = c.proven ? "proven" : `bound ${last.upper_bound_percent.toFixed(1)} %`;
    return `${robots}: ${last.explored_percent.toFixed(1)} % by epoch ${last.instant - 1} (${bound})`;
  });
  return parts.join("; ");
}

function PointChart(props: { study: Study; row: StudyRow }) {
  const el = useRef<HTMLDivElement>(null);
  const { row } = props;
  useEffect(() => studyCurvesChart(el.current!, row.curves ?? [], row.exploration_rate, pointName(props.study, row)), [row]);
  return <div ref={el} class="chart" id={`chart-point-${row.index}`} data-fleet-sizes={(row.curves ?? []).map((c) => c.fleet_size).join(",")} />;
}

function CurveCharts(props: { study: Study }) {
  const { study } = props;
  const drawn = study.table.filter((r) => r.curves && r.curves.length > 0);
  const sizes = (study.curve_fleet_sizes ?? []).join(", ");
  return (
    <section class="study-curves" aria-labelledby="curves-heading">
      <h2 id="curves-heading">Coverage curves</h2>
      <p class="hint">
        At each point, the most cells a fleet of each size ({sizes} robots of the point's profile) explores by each epoch:
        the plan found as a solid line (labelled with its fleet size at its end), the proven upper bound thin and dashed
        where it is higher, ERR dotted.
      </p>
      {drawn.length === 0 ? (
        <p>No point has its curves yet.</p>
      ) : (
        <div class="charts">
          {drawn.slice(0, MAX_CHARTS).map((row) => (
            <figure key={row.index}>
              <PointChart study={study} row={row} />
              <figcaption>{curvesText(row)}</figcaption>
            </figure>
          ))}
        </div>
      )}
      {drawn.length > MAX_CHARTS && <p class="hint">The first {MAX_CHARTS} points of {drawn.length}; the curves figure below draws them too.</p>}
    </section>
  );
}

const FIGURE_ALT: Record<string, string> = {
  curves: "Explored % by epoch at each point for each fleet size of the curves",
};

function figureAlt(name: string): string {
  if (FIGURE_ALT[name]) return FIGURE_ALT[name];
  return `Fleet size at each value of ${name.replace(/^fleet_size-/, "")}, one line per profile and per combination of the other keys`;
}

function StudyFigure(props: { name: string; links: { svg: string; png: string } }) {
  const [url, setUrl] = useState<string | null>(null);
  const [error, setError] = useState<string | null>(null);
  useEffect(() => {
    let made: string | null = null;
    let gone = false;
    // The image is fetched with the key (as the plan's downloads are), then shown from a blob: URL.
    getBlob(props.links.svg).then(
      (blob) => {
        if (gone) return;
        made = URL.createObjectURL(blob);
        setUrl(made);
      },
      (e) => !gone && setError(Errors.of(e).message),
    );
    return () => {
      gone = true;
      if (made) URL.revokeObjectURL(made);
    };
  }, [props.links.svg]);
  const save = async (path: string, ext: string) => {
    try {
      const href = URL.createObjectURL(await getBlob(path));
      const a = document.createElement("a");
      a.href = href;
      a.download = `${props.name}.${ext}`;
      document.body.append(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(href), 10_000);
    } catch (e) {
      setError(Errors.of(e).message);
    }
  };
  return (
    <figure class="study-figure" data-figure={props.name}>
      {url ? <img src={url} alt={figureAlt(props.name)} /> : !error && <p>Loading the figure…</p>}
      <figcaption>
        <code>{props.name}</code>{" "}
        <button type="button" onClick={() => void save(props.links.svg, "svg")}>
          <span aria-hidden="true">⤓ </span>SVG<span class="sr-only"> of {props.name}</span>
        </button>{" "}
        <button type="button" onClick={() => void save(props.links.png, "png")}>
          <span aria-hidden="true">⤓ </span>PNG<span class="sr-only"> of {props.name}</span>
        </button>
        {error && <span class="field-error" role="alert"> not available: {error}</span>}
      </figcaption>
    </figure>
  );
}

export function StudyPage(props: { id: string }) {
  const { canWrite } = useSession();
  const [study, setStudy] = useState<Study | null>(null);
  const [errors, setErrors] = useState(new Errors());
  useEffect(
    () => poll<Study>(`/studies/${props.id}`, setStudy, (e) => setErrors(Errors.of(e)), (s) => s.finished_at === null, 2),
    [props.id],
  );
  const cancel = useCancel(setStudy, (e) => setErrors(Errors.of(e)));
  if (!study) return <section><ProblemBox errors={errors} /><p>Loading…</p></section>;
  const finished = study.finished_at !== null;
  return (
    <section>
      <div class="page-head">
        <h1>{study.name}</h1>
        <StatusBadge status={study.status} />
        {canWrite && UNFINISHED.includes(study.status) && (
          <button type="button" id="cancel-study" onClick={() => void cancel(study)}>
            Cancel study
          </button>
        )}
      </div>
      <p class="meta">
        {study.progress.total} point(s) over {study.parameters.map((p, i) => <span key={p}>{i > 0 && " × "}<code>{p}</code></span>)} · created {when(study.created_at)}
        {study.finished_at && <> · finished {when(study.finished_at)}</>}
        {" "}· <a href="#/studies">all studies</a>
      </p>
      <ProblemBox errors={errors} />
      <div class={finished ? "study-progress-panel" : "study-progress-panel live"} aria-live="polite" id="study-progress">
        <ProgressBar study={study} words />
      </div>
      <PointTable study={study} />
      {study.curve_fleet_sizes && <CurveCharts study={study} />}
      {study.figures.length > 0 && (
        <section class="study-figures" aria-labelledby="figures-heading">
          <h2 id="figures-heading">Figures</h2>
          {finished ? (
            <div class="figures">
              {study.figures.map((name) => (
                <StudyFigure key={name} name={name} links={study.links.figures[name]} />
              ))}
            </div>
          ) : (
            <p class="hint">Drawn once every point has finished ({study.figures.join(", ")}).</p>
          )}
        </section>
      )}
    </section>
  );
}

/** The starting text: a 3 x 3-cell block at two ERRs, with coverage curves for 1 and 2 robots
 * (plans in well under a second a point). */
const EXAMPLE = {
  name: "ERR trade-off, 3 x 3 cells",
  scenario: {
    name: "30 m block",
    area: { width_m: 30, height_m: 30 },
    cell_size_m: 10,
    speed_mps: 1,
    epoch_s: 10,
    start: { x_m: 5, y_m: 5 },
    exploration_rate: 0.5,
    target_response_time_s: 40,
    fleet: { profile: "wheeled", available: 3 },
  },
  vary: { exploration_rate: [0.5, 0.9] },
  curves: { fleet_sizes: [1, 2] },
};

export function NewStudyPage() {
  const [json, setJson] = useState(JSON.stringify(EXAMPLE, null, 2));
  const [errors, setErrors] = useState(new Errors());
  const [busy, setBusy] = useState(false);
  const submit = async (e: Event) => {
    e.preventDefault();
    let body: unknown;
    try {
      body = JSON.parse(json);
    } catch (x) {
      setErrors(new Errors([], `The study is not valid JSON: ${x instanceof Error ? x.message : x}`));
      return;
    }
    setBusy(true);
    try {
      const study = await send<Study>("POST", "/studies", body, { "Idempotency-Key": crypto.randomUUID() });
      go(`#/studies/${study.id}`);
    } catch (x) {
      const found = Errors.of(x);
      // The detail joins every error with its pointer: list them once, under a count.
      const n = found.list.length;
      setErrors(n ? new Errors(found.list, n === 1 ? "One problem, at its place in the request:" : `${n} problems, each at its place in the request:`) : found);
    } finally {
      setBusy(false);
    }
  };
  const invalid = errors.message !== null || errors.list.length > 0;
  return (
    <section>
      <div class="page-head">
        <h1>New study</h1>
      </div>
      <form onSubmit={submit} class="new-study" noValidate>
        <div class="study-form">
          <Field label="Study (JSON, as POST /studies takes it)" pointer="" errors={new Errors()}>
            <textarea id="study-json" rows={28} spellcheck={false} value={json} onInput={(e) => setJson(e.currentTarget.value)} aria-invalid={invalid ? true : undefined} aria-describedby={invalid ? "study-problems" : "study-help"} />
          </Field>
          <div class="study-side">
            <div id="study-problems">
              <ProblemBox errors={errors} title="The service refused this study" />
            </div>
            <div class="hint" id="study-help">
              <p>
                <code>scenario</code> is a mission document; each key of <code>vary</code> is a dotted path into it (<code>exploration_rate</code>, <code>fleet.profile</code>, <code>area.width_m</code>, …) with the values to plan. The points are every combination, the last key fastest.
              </p>
              <p>
                <code>curves.fleet_sizes</code> (optional): at every point, the most cells each of these fleet sizes explores by each epoch.
              </p>
              <p>
                An error names its place in this request by a JSON pointer: <code>/vary/exploration_rate/1</code> for the second value of that key, <code>/scenario/…</code> for the base scenario, <code>/curves</code> for the curves.
              </p>
            </div>
          </div>
        </div>
        <div class="actions">
          <button type="submit" class="primary" id="submit-study" disabled={busy}>
            Start this study
          </button>
          <button type="button" onClick={() => { setJson(JSON.stringify(EXAMPLE, null, 2)); setErrors(new Errors()); }}>
            Reset to the example
          </button>
        </div>
      </form>
    </section>
  );
}
