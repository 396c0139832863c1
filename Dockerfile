# sarplan: the API (`sarplan serve`, which applies migrations before it starts) or a worker
# (`sarplan worker`), chosen by the command. Slim base, non-root user.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app
# The pinned runtime versions first (their own layer, rebuilt only when the lock changes), then the
# project alone; requirements/runtime.lock pins the build backend too.
COPY requirements/runtime.lock ./requirements/runtime.lock
RUN pip install --require-hashes -r requirements/runtime.lock
COPY pyproject.toml README.md alembic.ini ./
COPY app ./app
COPY workers ./workers
COPY migrations ./migrations
RUN pip install --no-deps --no-build-isolation . \
    && useradd --create-home --uid 10001 sarplan \
    && mkdir /data \
    && chown sarplan /data

# The installed package lives in site-packages; Alembic's folder stays here.
ENV SARPLAN_MIGRATIONS_DIR=/app/migrations
# Embedded mode (no SARPLAN_BROKER_URL) keeps its SQLite file ./sarplan.db here.
WORKDIR /data
USER sarplan

EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --retries=5 \
    CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2)"]
CMD ["sarplan", "serve", "--host", "0.0.0.0", "--port", "8000"]
