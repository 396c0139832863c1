// The sarplan dashboard: missions (live), a new mission, a plan, an execution (live), studies, profiles; a key prompt when
// the service needs API keys, and no create buttons for a viewer.
import { render } from "preact";
import { useCallback, useEffect, useState } from "preact/hooks";
import { ApiError, getJson, storeKey, storedKey } from "./api";
import { ExecutionPage } from "./pages/execution";
import { MissionPage } from "./pages/mission";
import { MissionsPage } from "./pages/missions";
import { NewMissionPage } from "./pages/new-mission";
import { ProfilesPage } from "./pages/profiles";
import { NewStudyPage, StudiesPage, StudyPage } from "./pages/studies";
import { useRoute } from "./router";
import { Session } from "./session";
import type { Me } from "./types";
import "./style.css";


function KeyPrompt(props: { onKey: (key: string) => void; error: string | null }) {
  const [key, setKey] = useState("");
  return (
    <main id="main" class="key-prompt">
      <h1>sarplan</h1>
      <form
        onSubmit={(e) => {
          e.preventDefault();
          props.onKey(key.trim());
        }}
      >
        <p>This service needs an API key. Ask your administrator for one (<code>sarplan keys create</code>).</p>
        <div class={"field" + (props.error ? " has-error" : "")}>
          <label for="api-key">API key</label>
          <input id="api-key" type="password" autocomplete="off" spellcheck={false} required value={key} onInput={(e) => setKey(e.currentTarget.value)} />
          {props.error && (
            <p class="field-error" role="alert">
              <span aria-hidden="true">⚠ </span>
              {props.error}
            </p>
          )}
        </div>
        <p class="hint">The key is kept in this browser tab only (session storage) and sent as <code>Authorization: Bearer</code>.</p>
        <button type="submit" class="primary">
          Use this key
        </button>
      </form>
    </main>
  );
}

const NAV: [string, string, string][] = [
  ["missions", "#/missions", "Missions"],
  ["new", "#/missions/new", "New mission"],
  ["studies", "#/studies", "Studies"],
  ["profiles", "#/profiles", "Profiles"],
];

function App() {
  const route = useRoute();
  const [me, setMe] = useState<Me | null>(null);
  const [keyError, setKeyError] = useState<string | null>(null);
  const [needKey, setNeedKey] = useState(false);
  const [fatal, setFatal] = useState<string | null>(null);

  const whoAmI = useCallback(async () => {
    try {
      setMe(await getJson<Me>("/me"));
      setNeedKey(false);
    } catch (e) {
      if (e instanceof ApiError && e.status === 401) {
        if (storedKey()) setKeyError(e.message);
        storeKey(null);
        setNeedKey(true);
      } else setFatal(e instanceof Error ? e.message : String(e));
    }
  }, []);
  useEffect(() => void whoAmI(), [whoAmI]);

  if (needKey)
    return (
      <KeyPrompt
        error={keyError}
        onKey={(key) => {
          storeKey(key);
          setKeyError(null);
          void whoAmI();
        }}
      />
    );
  if (fatal) return <main id="main"><p class="problem" role="alert">The service cannot be reached: {fatal}</p></main>;
  if (!me) return <main id="main"><p>Loading…</p></main>;
  const canWrite = me.role !== "viewer";
  const current = route.page === "mission" || route.page === "execution" ? "missions" : route.page === "study" || route.page === "new-study" ? "studies" : route.page;
  return (
    <Session.Provider value={{ me, canWrite }}>
      <a class="skip" href="#main">Skip to content</a>
      <header class="top">
        <span class="brand">sarplan</span>
        <nav aria-label="Main">
          {NAV.filter(([page]) => page !== "new" || canWrite).map(([page, href, label]) => (
            <a key={page} href={href} aria-current={current === page ? "page" : undefined}>
              {label}
            </a>
          ))}
        </nav>
        <span class="who" data-role={me.role}>
          {me.open_mode ? "open mode (no key)" : `${me.tenant} · ${me.role}`}
          {!me.open_mode && (
            <button
              type="button"
              class="link"
              onClick={() => {
                storeKey(null);
                setMe(null);
                setNeedKey(true);
              }}
            >
              Forget key
            </button>
          )}
        </span>
      </header>
      <main id="main" tabIndex={-1}>
        {route.page === "missions" && <MissionsPage />}
        {route.page === "new" && (canWrite ? <NewMissionPage /> : <p>A viewer key cannot create missions.</p>)}
        {route.page === "mission" && <MissionPage id={route.id} key={route.id} />}
        {route.page === "execution" && <ExecutionPage id={route.id} key={route.id} />}
        {route.page === "profiles" && <ProfilesPage />}
        {route.page === "studies" && <StudiesPage />}
        {route.page === "new-study" && (canWrite ? <NewStudyPage /> : <p>A viewer key cannot create studies.</p>)}
        {route.page === "study" && <StudyPage id={route.id} key={route.id} />}
      </main>
    </Session.Provider>
  );
}

render(<App />, document.getElementById("app")!);
