// Who the dashboard acts as (GET /me): a viewer sees no create, cancel or edit controls.
import { createContext } from "preact";
import { useContext } from "preact/hooks";
import type { Me } from "./types";

export const Session = createContext<{ me: Me; canWrite: boolean }>({
  me: { tenant: "default", role: "viewer", open_mode: false },
  canWrite: false,
});
export const useSession = () => useContext(Session);
