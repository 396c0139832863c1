// Calls to the sarplan API from the page: the key (kept in sessionStorage, sent as a Bearer
// token), problem documents as errors, and polling with ETag / If-None-Match.
import type { Problem } from "./types";

const KEY = "sarplan.key";

export function storedKey(): string | null {
  return sessionStorage.getItem(KEY);
}
export function storeKey(key: string | null): void {
  if (key) sessionStorage.setItem(KEY, key);
  else sessionStorage.removeItem(KEY);
}

export class ApiError extends Error {
  constructor(readonly status: number, readonly problem: Problem) {
    super(problem.detail ?? problem.title);
  }
}

function headers(extra: Record<string, string> = {}): Headers {
  const h = new Headers({ Accept: "application/json", ...extra });
  const key = storedKey();
  if (key) h.set("Authorization", `Bearer ${key}`);
  return h;
}

async function failure(response: Response): Promise<ApiError> {
  let problem: Problem;
  try {
    problem = (await response.json()) as Problem;
  } catch {
    problem = { type: "about:blank", title: response.statusText, status: response.status };
  }
  return new ApiError(response.status, problem);
}

export async function getJson<T>(path: string): Promise<T> {
  const response = await fetch(path, { headers: headers(), cache: "no-store" });
  if (!response.ok) throw await failure(response);
  return (await response.json()) as T;
}

export async function send<T>(method: string, path: string, body?: unknown, extra: Record<string, string> = {}): Promise<T> {
  const init: RequestInit = { method, headers: headers(extra), cache: "no-store" };
  if (body !== undefined) {
    init.body = JSON.stringify(body);
    (init.headers as Headers).set("Content-Type", "application/json");
  }
  const response = await fetch(path, init);
  if (!response.ok) throw await failure(response);
  return (response.status === 204 ? undefined : await response.json()) as T;
}

/** One conditional read: `null` when the document is unchanged since `etag` (a 304). */
export async function getIfChanged<T>(path: string, etag: string | null): Promise<{ body: T; etag: string | null; retryAfterS: number | null } | null> {
  const extra: Record<string, string> = etag ? { "If-None-Match": etag } : {};
  const response = await fetch(path, { headers: headers(extra), cache: "no-store" });
  if (response.status === 304) return null;
  if (!response.ok) throw await failure(response);
  const retry = response.headers.get("Retry-After");
  return { body: (await response.json()) as T, etag: response.headers.get("ETag"), retryAfterS: retry ? Number(retry) : null };
}

/** Poll `path` every `intervalS` (or the server's Retry-After) while `keepGoing` says so,
 * sending the last ETag, and call `onChange` with each new version. Returns a stop function. */
export function poll<T>(path: string, onChange: (body: T) => void, onError: (e: unknown) => void, keepGoing: (body: T) => boolean, intervalS = 2): () => void {
  let etag: string | null = null;
  let stopped = false;
  let timer: number | undefined;
  let last: T | undefined;
  const round = async () => {
    let wait = intervalS;
    try {
      const answer = await getIfChanged<T>(path, etag);
      if (answer !== null) {
        etag = answer.etag;
        last = answer.body;
        if (answer.retryAfterS) wait = Math.max(1, Math.min(answer.retryAfterS, 10));
        if (!stopped) onChange(answer.body);
      }
    } catch (e) {
      if (!stopped) onError(e);
    }
    if (!stopped && (last === undefined || keepGoing(last))) timer = window.setTimeout(round, wait * 1000);
  };
  void round();
  return () => {
    stopped = true;
    if (timer !== undefined) window.clearTimeout(timer);
  };
}

/** A file the service serves (a figure, an export) fetched with the key: a plain link or
 * `<img src>` would not carry the Authorization header. */
export async function getBlob(path: string): Promise<Blob> {
  const response = await fetch(path, { headers: headers({ Accept: "*/*" }), cache: "no-store" });
  if (!response.ok) throw await failure(response);
  return await response.blob();
}
