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
# The pinned runtime versions (requirements/runtime.lock, made by scripts/lock.sh), then the project.
python -m pip install -q --require-hashes -r requirements/runtime.lock
python -m pip install -q --no-deps --no-build-isolation -e .
exec sarplan serve "$@"
