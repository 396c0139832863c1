// Energy profiles: the paper's two (read-only) and the tenant's own, with create and edit.
import { useEffect, useState } from "preact/hooks";
import { getJson, send } from "../api";
import { useSession } from "../session";
import { Errors, Field, ProblemBox, fieldId } from "../ui";
import type { ProfileDoc } from "../types";

const POWERS: [keyof ProfileDoc, string][] = [
  ["rx_w", "Reception P_RX [W]"],
  ["tx_w", "Transmission P_TX [W]"],
  ["sensing_w", "Sensing P_SEN [W]"],
  ["idle_w", "Idle [W]"],
  ["battery_j", "Battery [J]"],
  ["max_speed_mps", "Maximum speed [m/s]"],
];

type Draft = Record<string, string>;

function draftOf(p: ProfileDoc | null): Draft {
  if (!p) return { name: "", description: "", rx_w: "", tx_w: "", sensing_w: "", idle_w: "", battery_j: "", max_speed_mps: "", motion: "1:10" };
  const d: Draft = { name: p.name, description: p.description ?? "", motion: p.motion_w_at_mps.map(([s, w]) => `${s}:${w}`).join(", ") };
  for (const [k] of POWERS) d[k] = String(p[k]);
  return d;
}

function ProfileForm(props: { editing: ProfileDoc | null; onDone: () => void }) {
  const [draft, setDraft] = useState(draftOf(props.editing));
  const [errors, setErrors] = useState(new Errors());
  const set = (k: string, v: string) => setDraft({ ...draft, [k]: v });
  const submit = async (e: Event) => {
    e.preventDefault();
    const body: Record<string, unknown> = { name: draft.name };
    if (draft.description) body.description = draft.description;
    for (const [k] of POWERS) body[k] = draft[k] === "" ? null : Number(draft[k]);
    body.motion_w_at_mps = draft.motion
      .split(",")
      .map((pair) => pair.split(":").map((v) => Number(v.trim())))
      .filter((pair) => pair.length === 2);
    try {
      if (props.editing) await send("PUT", `/profiles/${encodeURIComponent(props.editing.name)}`, body);
      else await send("POST", "/profiles", body);
      props.onDone();
    } catch (x) {
      setErrors(Errors.of(x));
    }
  };
  return (
    <form class="profile-form" onSubmit={submit} noValidate>
      <h2>{props.editing ? `Edit ${props.editing.name}` : "New profile"}</h2>
      <div class="row">
        <Field label="Name" pointer="/name" errors={errors}>
          <input id={fieldId("/name")} value={draft.name} disabled={!!props.editing} onInput={(e) => set("name", e.currentTarget.value)} />
        </Field>
        <Field label="Description" pointer="/description" errors={errors}>
          <input id={fieldId("/description")} value={draft.description} onInput={(e) => set("description", e.currentTarget.value)} />
        </Field>
      </div>
      <div class="row wrap">
        {POWERS.map(([k, label]) => (
          <Field key={k} label={label} pointer={`/${k}`} errors={errors}>
            <input id={fieldId(`/${k}`)} type="number" step="any" value={draft[k]} onInput={(e) => set(k, e.currentTarget.value)} />
          </Field>
        ))}
      </div>
      <Field label="Motion power: speed:watts pairs" pointer="/motion_w_at_mps" errors={errors} hint="e.g. 0.5:53.26, 1:108.86, 2:211.22">
        <input id={fieldId("/motion_w_at_mps")} value={draft.motion} onInput={(e) => set("motion", e.currentTarget.value)} />
      </Field>
      <ProblemBox errors={errors} claimed={["/name", "/description", "/motion_w_at_mps", ...POWERS.map(([k]) => `/${k}`)]} />
      <div class="actions">
        <button type="submit" class="primary">{props.editing ? "Save" : "Create profile"}</button>
        <button type="button" onClick={props.onDone}>Close</button>
      </div>
    </form>
  );
}

export function ProfilesPage() {
  const { canWrite } = useSession();
  const [profiles, setProfiles] = useState<ProfileDoc[] | null>(null);
  const [errors, setErrors] = useState(new Errors());
  const [editing, setEditing] = useState<ProfileDoc | null | "new">(null);
  const load = () => getJson<ProfileDoc[]>("/profiles").then(setProfiles, (e) => setErrors(Errors.of(e)));
  useEffect(() => void load(), []);
  return (
    <section>
      <div class="page-head">
        <h1>Energy profiles</h1>
        {canWrite && editing === null && (
          <button type="button" class="primary" id="new-profile" onClick={() => setEditing("new")}>
            New profile
          </button>
        )}
      </div>
      <ProblemBox errors={errors} />
      {editing !== null && (
        <ProfileForm
          key={editing === "new" ? "new" : editing.name}
          editing={editing === "new" ? null : editing}
          onDone={() => {
            setEditing(null);
            void load();
          }}
        />
      )}
      {profiles && (
        <div class="table-wrap">
          <table class="profiles">
            <thead>
              <tr>
                <th scope="col">Name</th>
                <th scope="col">P_RX / P_TX / P_SEN / idle [W]</th>
                <th scope="col">Motion [W at m/s]</th>
                <th scope="col">Battery</th>
                <th scope="col">Max speed</th>
                <th scope="col">Kind</th>
                {canWrite && <th scope="col"><span class="sr-only">Actions</span></th>}
              </tr>
            </thead>
            <tbody>
              {profiles.map((p) => (
                <tr key={p.name} data-profile={p.name}>
                  <td>
                    <strong>{p.name}</strong>
                    {p.description && <br />}
                    {p.description && <small>{p.description}</small>}
                  </td>
                  <td>{[p.rx_w, p.tx_w, p.sensing_w, p.idle_w].join(" / ")}</td>
                  <td>{p.motion_w_at_mps.map(([s, w]) => `${w} at ${s}`).join(", ")}</td>
                  <td>{(p.battery_j / 1000).toFixed(1)} kJ</td>
                  <td>{p.max_speed_mps} m/s</td>
                  <td>{p.read_only ? "built in (read-only)" : "custom"}</td>
                  {canWrite && (
                    <td>
                      {!p.read_only && (
                        <button type="button" onClick={() => setEditing(p)}>
                          Edit<span class="sr-only"> {p.name}</span>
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
