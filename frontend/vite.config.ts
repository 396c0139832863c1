import { defineConfig } from "vite";

// The build lands inside the Python package (app/web/dist), committed, so that `sarplan serve`
// needs no JavaScript toolchain. Hashed asset names may be cached for ever; index.html is not.
export default defineConfig({
  base: "/",
  build: {
    outDir: process.env.SARPLAN_DASHBOARD_OUT ?? "../app/web/dist",
    emptyOutDir: true,
    assetsDir: "assets",
    sourcemap: false,
    // One file per page load is plenty for a dashboard of this size; no module preload polyfill
    // (it would be an inline script, which the Content-Security-Policy forbids).
    modulePreload: { polyfill: false },
    assetsInlineLimit: 0,
  },
});
