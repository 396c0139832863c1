// Small shared pieces: a labelled field that shows the API's error for its JSON pointer beside
// it, problem messages, status badges (a symbol and a word, never colour alone), formatting.
import type { ComponentChildren } from "preact";
import { ApiError } from "./api";
import type { FieldError, MissionStatus } from "./types";

export function fieldId(pointer: string): string {
  return "f" + pointer.replace(/[^A-Za-z0-9]+/g, "-");
}

/** Errors keyed by JSON pointer; `forPointer` finds the error of a field or of anything in it. */
export class Errors {
  constructor(readonly list: FieldError[] = [], readonly message: string | null = null) {}
  static of(e: unknown): Errors {
    if (e instanceof ApiError) return new Errors(e.problem.errors ?? [], e.problem.detail ?? e.problem.title);
    return new Errors([], String(e));
  }
  forPointer(pointer: string, exact = false): string | null {
    const found = this.list.filter((x) => x.pointer === pointer || (!exact && x.pointer.startsWith(pointer + "/")));
    return found.length ? found.map((x) => x.detail).join("; ") : null;
  }
  unclaimed(claimed: string[]): FieldError[] {
    return this.list.filter((x) => !claimed.some((p) => x.pointer === p || x.pointer.startsWith(p + "/")));
  }
}

export function Field(props: { label: string; pointer: string; errors: Errors; hint?: string; children: ComponentChildren; exact?: boolean }) {
  const error = props.errors.forPointer(props.pointer, props.exact);
  const id = fieldId(props.pointer);
  return (
    <div class={"field" + (error ? " has-error" : "")} data-pointer={props.pointer}>
      <label for={id}>{props.label}</label>
      {props.children}
      {props.hint && <small class="hint">{props.hint}</small>}
      {error && (
        <p class="field-error" id={id + "-error"} role="alert">
          <span aria-hidden="true">⚠ </span>
          {error}
        </p>
      )}
    </div>
  );
}

export function ProblemBox(props: { errors: Errors; claimed?: string[]; title?: string }) {
  const { errors } = props;
  if (!errors.message && errors.list.length === 0) return null;
  const rest = errors.unclaimed(props.claimed ?? []);
  return (
    <div class="problem" role="alert">
      <strong>
        <span aria-hidden="true">⚠ </span>
        {props.title ?? "The service refused this"}
      </strong>
      {errors.list.length > 0 && rest.length === 0 ? (
        <p>
          {errors.list.length === 1 ? "One field needs" : `${errors.list.length} fields need`} correcting: see the
          marks beside {errors.list.length === 1 ? "it" : "them"}.
        </p>
      ) : (
        errors.message && <p>{errors.message}</p>
      )}
      {rest.length > 0 && (
        <ul>
          {rest.map((x) => (
            <li key={x.pointer}>
              <code>{x.pointer || "/"}</code>: {x.detail}
            </li>
          ))}
        </ul>
      )}
    </div>
  );
}

const STATUS_SYMBOL: Record<MissionStatus, string> = {
  queued: "◷",
  running: "▶",
  canceling: "■",
  succeeded: "✔",
  failed: "✖",
  canceled: "⊘",
};

export function StatusBadge(props: { status: MissionStatus }) {
  return (
    <span class={`badge status-${props.status}`} data-status={props.status}>
      <span aria-hidden="true">{STATUS_SYMBOL[props.status]} </span>
      {props.status}
    </span>
  );
}

export function seconds(s: number | null | undefined): string {
  if (s === null || s === undefined) return "–";
  return s >= 120 ? `${s.toFixed(0)} s (${(s / 60).toFixed(1)} min)` : `${Number(s.toFixed(2))} s`;
}

export function percent(f: number | null | undefined): string {
  return f === null || f === undefined ? "–" : `${(100 * f).toFixed(1)} %`;
}

export function when(iso: string | null): string {
  return iso ? new Date(iso).toLocaleString() : "–";
}
