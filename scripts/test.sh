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
# The locks must say what pyproject.toml says (a dependency added there and not locked would never
# be installed); then the pinned versions of requirements/dev.lock, which pins pip and the build
# backend too; then the project itself, resolving nothing more.
bash scripts/lock.sh --check
python -m pip install -q --require-hashes -r requirements/dev.lock
python -m pip install -q --no-deps --no-build-isolation -e .

# Known vulnerabilities in what was just installed fail the run; so does an audit that reached no
# vulnerability source (scripts/audit.py says what it could and could not audit, and why).
python scripts/audit.py

bash scripts/ensure_services.sh

# The dashboard's browser tests (tests/web) drive Debian's Chromium: Playwright's own browser
# download cannot be reached from here.
if [ ! -x /usr/bin/chromium ]; then
  echo "installing Debian's chromium for the browser tests"
  apt-get update -qq >/dev/null
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi

# Every run has its own id: its own test database (created and dropped by the tests) and its own
# Celery queue, so two runs on one machine never disturb each other.
export SARPLAN_TEST_RUN_ID="${SARPLAN_TEST_RUN_ID:-$$_$(date +%s)}"
export SARPLAN_TEST_DATABASE_URL="${SARPLAN_TEST_DATABASE_URL:-postgresql+psycopg://postgres@127.0.0.1:5432/sarplan_test_${SARPLAN_TEST_RUN_ID}}"
export SARPLAN_TEST_REDIS_URL="${SARPLAN_TEST_REDIS_URL:-redis://127.0.0.1:6379/15}"

ruff check .
ruff format --check .
mypy
lint-imports
# Two pytest processes, a test file each at a time: the fault suite spends most of its time
# waiting for leases and outages, the planner tests compute, so the two overlap well on 2 cores.
pytest -n "${SARPLAN_TEST_PROCESSES:-2}" --dist loadfile "$@"
