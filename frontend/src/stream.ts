// Server-Sent Events read with fetch: EventSource cannot send the Authorization header the
// service's keys need. The stream resumes after a drop with Last-Event-ID, waiting the
// server's `retry:` (or 3 s), and says whether it is connected, so that a view can show
// "live" or "reconnecting" (and, where the service has no streams, fall back to polling).
import { storedKey } from "./api";

export interface StreamEvent {
  event: string;
  id: string | null;
  data: string;
}

export interface StreamHandlers {
  onEvent: (e: StreamEvent) => void;
  /** Connected (true) or lost and retrying (false). */
  onState?: (live: boolean) => void;
  /** The service refused the stream (an HTTP error): no retry when this returns false. */
  onRefused?: (status: number) => boolean;
}

/** Split an event-stream body into events; returns the unparsed tail. */
export function parseEvents(text: string, emit: (e: StreamEvent) => void, retry: (ms: number) => void): string {
  const blocks = text.split(/\r?\n\r?\n/);
  const tail = blocks.pop() ?? "";
  for (const block of blocks) {
    let event = "message";
    let id: string | null = null;
    const data: string[] = [];
    for (const line of block.split(/\r?\n/)) {
      if (line.startsWith(":")) continue; // a heartbeat or comment
      const colon = line.indexOf(":");
      const field = colon < 0 ? line : line.slice(0, colon);
      const value = colon < 0 ? "" : line.slice(colon + 1).replace(/^ /, "");
      if (field === "event") event = value;
      else if (field === "data") data.push(value);
      else if (field === "id") id = value;
      else if (field === "retry" && /^\d+$/.test(value)) retry(Number(value));
    }
    if (data.length) emit({ event, id, data: data.join("\n") });
  }
  return tail;
}

/** Follow the stream at `path` until the returned stop function is called. */
export function follow(path: string, handlers: StreamHandlers): () => void {
  let stopped = false;
  let lastId: string | null = null;
  let retryMs = 3000;
  let controller: AbortController | null = null;
  let timer: number | undefined;
  const connect = async () => {
    controller = new AbortController();
    const headers = new Headers({ Accept: "text/event-stream" });
    const key = storedKey();
    if (key) headers.set("Authorization", `Bearer ${key}`);
    if (lastId !== null) headers.set("Last-Event-ID", lastId);
    try {
      const response = await fetch(path, { headers, cache: "no-store", signal: controller.signal });
      if (!response.ok || !response.body) {
        if (handlers.onRefused && !handlers.onRefused(response.status)) return;
        throw new Error(`HTTP ${response.status}`);
      }
      handlers.onState?.(true);
      const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
      let buffer = "";
      for (;;) {
        const { value, done } = await reader.read();
        if (done) break;
        buffer = parseEvents(
          buffer + value,
          (e) => {
            if (e.id !== null) lastId = e.id;
            if (!stopped) handlers.onEvent(e);
          },
          (ms) => (retryMs = ms),
        );
      }
    } catch {
      /* dropped: retry below */
    }
    if (stopped) return;
    handlers.onState?.(false);
    timer = window.setTimeout(() => void connect(), retryMs);
  };
  void connect();
  return () => {
    stopped = true;
    controller?.abort();
    if (timer !== undefined) window.clearTimeout(timer);
  };
}
