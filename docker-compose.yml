# sarplan with PostgreSQL, Redis and Celery workers: `docker compose up --build`, then
# http://127.0.0.1:8000/docs. Scale workers with `docker compose up --scale worker=4`.
# The API listens on 0.0.0.0 inside its container, so it needs an API key before it starts
# (it refuses to run open there): first
#   docker compose run --rm api sarplan keys create --tenant ops --role admin
# and send the printed key as `Authorization: Bearer <key>`. SARPLAN_AUTH=off runs it open; an open
# service answers only to localhost:8000, 127.0.0.1:8000 and [::1]:8000 unless SARPLAN_ALLOWED_HOSTS
# (a JSON list) names the hosts its clients use (README "Hostile input and HTTP").
x-sarplan-env: &sarplan-env
  SARPLAN_DATABASE_URL: postgresql+psycopg://sarplan:sarplan@postgres:5432/sarplan
  SARPLAN_BROKER_URL: redis://redis:6379/0
  SARPLAN_LOG_LEVEL: INFO
  SARPLAN_AUTH: auto

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: sarplan
      POSTGRES_PASSWORD: sarplan
      POSTGRES_DB: sarplan
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U sarplan -d sarplan"]
      interval: 5s
      timeout: 3s
      retries: 20

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20

  api:
    build: .
    # Two API processes on the one port (broker mode: they share PostgreSQL and Redis).
    command: ["sarplan", "serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    environment: *sarplan-env
    ports:
      - "8000:8000"
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2)"
      interval: 10s
      timeout: 3s
      retries: 10
      start_period: 20s

  worker:
    build: .
    # Each replica's container has a hostname of its own, so this name is unique per worker
    # (sarplan worker's default, sarplan-<pid>-<random>@<host>, is too, but cannot be pinged).
    command: ["sarplan", "worker", "--name", "sarplan@%h"]
    environment: *sarplan-env
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
      # The API applies the migrations; workers start on the migrated schema.
      api:
        condition: service_healthy
    healthcheck:
      test: ["CMD-SHELL", "celery -A workers.celery_app inspect ping -d sarplan@$$HOSTNAME"]
      interval: 30s
      timeout: 10s
      retries: 5
      start_period: 20s

volumes:
  pgdata:
  redisdata:
