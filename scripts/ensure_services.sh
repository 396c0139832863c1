#!/usr/bin/env bash
# Make sure the PostgreSQL and Redis that the tests talk to are up; start them if they are not.
# Fails (never skips) when a service cannot be reached.
set -euo pipefail

PGHOST_ADDR="${SARPLAN_TEST_PG_HOST:-127.0.0.1}"
PGPORT_NUM="${SARPLAN_TEST_PG_PORT:-5432}"
REDIS_PORT="${SARPLAN_TEST_REDIS_PORT:-6379}"

pg_up() { pg_isready -h "$PGHOST_ADDR" -p "$PGPORT_NUM" -q 2>/dev/null; }
redis_up() { redis-cli -h 127.0.0.1 -p "$REDIS_PORT" ping 2>/dev/null | grep -q PONG; }

if ! pg_up; then
  echo "PostgreSQL is down; starting it" >&2
  if command -v pg_ctlcluster >/dev/null 2>&1; then
    pg_ctlcluster --skip-systemctl-redirect "$(ls /etc/postgresql | head -n1)" main start || true
  fi
  for _ in $(seq 1 30); do pg_up && break; sleep 1; done
fi
if ! redis_up; then
  echo "Redis is down; starting it" >&2
  if command -v redis-server >/dev/null 2>&1; then
    mkdir -p /var/lib/redis /var/log/redis
    redis-server --daemonize yes --bind 127.0.0.1 -::1 --port "$REDIS_PORT" --save "" \
      --appendonly no --dir /var/lib/redis --logfile /var/log/redis/ci.log || true
  fi
  for _ in $(seq 1 30); do redis_up && break; sleep 1; done
fi
pg_up || { echo "PostgreSQL is not reachable at $PGHOST_ADDR:$PGPORT_NUM" >&2; exit 1; }
redis_up || { echo "Redis is not reachable at 127.0.0.1:$REDIS_PORT" >&2; exit 1; }
echo "PostgreSQL and Redis are up" >&2
