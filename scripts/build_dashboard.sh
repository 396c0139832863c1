#!/usr/bin/env bash
# Build the dashboard (frontend/) into the Python package (app/web/dist), from the committed
# package-lock.json: `npm ci`, then `npm run build` (tsc, then Vite). The built files are
# committed, so serving needs no JavaScript toolchain; run this after changing frontend/.
#   --check   build into a temporary folder and compare with the committed app/web/dist
#             (exit 1, listing the differences, if they differ)
set -euo pipefail
cd "$(dirname "$0")/../frontend"

npm ci --no-audit --no-fund --loglevel=error
if [ "${1:-}" = "--check" ]; then
  out="$(mktemp -d)"
  trap 'rm -rf "$out"' EXIT
  SARPLAN_DASHBOARD_OUT="$out" npm run --silent build -- --logLevel warn
  if diff -r "$out" ../app/web/dist; then
    echo "app/web/dist is what frontend/ builds (byte for byte)"
  else
    echo "app/web/dist differs from a build of frontend/: run bash scripts/build_dashboard.sh and commit" >&2
    exit 1
  fi
else
  npm run --silent build -- --logLevel warn
  echo "built app/web/dist"
fi
