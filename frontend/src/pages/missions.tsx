// The missions list, polled with If-None-Match (a 304 costs the service almost nothing), with
// each mission's live progress: the fleet size being tried, trials so far, the best plan so far.
import { useEffect, useState } from "preact/hooks";
import { poll, send } from "../api";
import { useSession } from "../session";
import { Errors, ProblemBox, StatusBadge, percent, seconds, when } from "../ui";
import { FINISHED, type Mission, type MissionPage } from "../types";

export function progressText(m: Mission): string {
  const p = m.progress;
  const parts: string[] = [];
  if (p.trying_fleet_size !== null) parts.push(`trying ${p.trying_fleet_size} robot(s)`);
  parts.push(`${p.trials_finished} trial(s)`);
  if (p.best) parts.push(`best so far: ${p.best.fleet_size} robot(s), ${seconds(p.best.completion_s)}`);
  return parts.join(" · ");
}

export function MissionsPage() {
  const { canWrite } = useSession();
  const [page, setPage] = useState<MissionPage | null>(null);
  const [errors, setErrors] = useState(new Errors());
  useEffect(
    () =>
      poll<MissionPage>("/missions?limit=50", (p) => {
        setPage(p);
        setErrors(new Errors());
      }, (e) => setErrors(Errors.of(e)), () => true),
    [],
  );
  const cancel = async (m: Mission) => {
    try {
      await send("POST", `/missions/${m.id}/cancel`);
    } catch (e) {
      setErrors(Errors.of(e));
    }
  };
  return (
    <section>
      <div class="page-head">
        <h1>Missions</h1>
        {canWrite && (
          <a class="button primary" href="#/missions/new" id="new-mission">
            New mission
          </a>
        )}
      </div>
      <ProblemBox errors={errors} />
      {page === null ? (
        <p>Loading…</p>
      ) : page.items.length === 0 ? (
        <p>No missions yet.</p>
      ) : (
        <div class="table-wrap">
          <table class="missions">
            <thead>
              <tr>
                <th scope="col">Mission</th>
                <th scope="col">Status</th>
                <th scope="col">Progress</th>
                <th scope="col">Result</th>
                <th scope="col">Created</th>
                {canWrite && <th scope="col"><span class="sr-only">Actions</span></th>}
              </tr>
            </thead>
            <tbody>
              {page.items.map((m) => (
                <tr key={m.id} data-mission={m.id}>
                  <td>
                    <a href={`#/missions/${m.id}`}>{m.name}</a>
                    {m.parent_id && <small> (replan)</small>}
                    <br />
                    <small>{m.profile}</small>
                  </td>
                  <td>
                    <StatusBadge status={m.status} />
                  </td>
                  <td class="progress-cell">{progressText(m)}</td>
                  <td>
                    {m.result
                      ? `${m.result.fleet_size ?? "no"} robot(s), ${seconds(m.result.completion_s)}, ${percent(m.result.explored_fraction)} explored (${m.result.status})`
                      : m.error
                        ? m.error.title
                        : "–"}
                  </td>
                  <td>{when(m.created_at)}</td>
                  {canWrite && (
                    <td>
                      {!FINISHED.includes(m.status) && m.status !== "canceling" && (
                        <button type="button" onClick={() => void cancel(m)}>
                          Cancel<span class="sr-only"> {m.name}</span>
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
