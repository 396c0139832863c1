#!/usr/bin/env bash
# The one test command (README "Run the tests"): set up everything on a fresh machine, then run
# the linters, the import contracts and the whole test suite against real PostgreSQL and Redis.
set -euo pipefail
cd "$(dirname "$0")/.."

PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
. .venv/bin/activate
python -m pip install -q --upgrade pip >/dev/null
python -m pip install -q -e '.[dev]'

bash scripts/ensure_services.sh

export SARPLAN_TEST_DATABASE_URL="${SARPLAN_TEST_DATABASE_URL:-postgresql+psycopg://postgres@127.0.0.1:5432/sarplan_test}"
export SARPLAN_TEST_REDIS_URL="${SARPLAN_TEST_REDIS_URL:-redis://127.0.0.1:6379/15}"
# A fresh test database for every run.
psql -h 127.0.0.1 -U postgres -d postgres -q -v ON_ERROR_STOP=1 \
  -c "DROP DATABASE IF EXISTS sarplan_test WITH (FORCE)" \
  -c "CREATE DATABASE sarplan_test" >/dev/null

ruff check .
ruff format --check .
mypy
lint-imports
pytest "$@"
