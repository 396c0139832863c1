#!/usr/bin/env bash
# Start sarplan on a fresh machine: virtualenv, install, migrate, serve. Embedded default (SQLite
# ./sarplan.db, planning in child processes) unless SARPLAN_DATABASE_URL / SARPLAN_BROKER_URL
# point at PostgreSQL and Redis. Extra arguments go to `sarplan serve` (e.g. --host 0.0.0.0).
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip >/dev/null
python -m pip install -q -e .
exec sarplan serve "$@"
