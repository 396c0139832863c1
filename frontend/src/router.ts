// Hash routes, so that the service serves one page (/) and every view has a URL.
import { useEffect, useState } from "preact/hooks";

export type Route =
  | { page: "missions" }
  | { page: "new" }
  | { page: "mission"; id: string }
  | { page: "execution"; id: string }
  | { page: "profiles" }
  | { page: "studies" }
  | { page: "new-study" }
  | { page: "study"; id: string };

export function parse(hash: string): Route {
  const parts = hash.replace(/^#\/?/, "").split("/").filter(Boolean);
  if (parts[0] === "missions" && parts[1] === "new") return { page: "new" };
  if (parts[0] === "missions" && parts[1]) return { page: "mission", id: decodeURIComponent(parts[1]) };
  if (parts[0] === "executions" && parts[1]) return { page: "execution", id: decodeURIComponent(parts[1]) };
  if (parts[0] === "profiles") return { page: "profiles" };
  if (parts[0] === "studies" && parts[1] === "new") return { page: "new-study" };
  if (parts[0] === "studies" && parts[1]) return { page: "study", id: decodeURIComponent(parts[1]) };
  if (parts[0] === "studies") return { page: "studies" };
  return { page: "missions" };
}

export function go(hash: string): void {
  window.location.hash = hash;
}

export function useRoute(): Route {
  const [route, setRoute] = useState(parse(window.location.hash));
  useEffect(() => {
    const changed = () => setRoute(parse(window.location.hash));
    window.addEventListener("hashchange", changed);
    return () => window.removeEventListener("hashchange", changed);
  }, []);
  return route;
}
