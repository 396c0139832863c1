#!/usr/bin/env bash
# Regenerate the lock files from pyproject.toml: every dependency, transitively, at an exact version
# with the hashes of all its files on PyPI, for the one target (CPython 3.11 on Linux x86_64).
#   requirements/dev.lock      runtime + dev + bench extras; scripts/test.sh installs it
#   requirements/runtime.lock  runtime only; scripts/serve.sh and the Dockerfile install it
# dev.lock is resolved first and runtime.lock under it as a constraint, so runtime.lock is a subset of
# dev.lock at the same versions. Both also pin requirements/build.in (pip, setuptools, wheel): the
# project itself is then installed with --no-build-isolation, so nothing unpinned is fetched to build it.
#
#   bash scripts/lock.sh                          keep the current pins; add or drop what pyproject.toml changed
#   bash scripts/lock.sh --upgrade                newest versions that pyproject.toml allows
#   bash scripts/lock.sh --upgrade-package NAME   move one package (repeatable)
#   bash scripts/lock.sh --check                  fail if the locks are not what pyproject.toml gives
#                                                 (scripts/test.sh runs this; it writes nothing)
#
# Resolution is by uv (a pinned release, in a throwaway virtualenv) against PyPI alone: no local wheel
# folders or extra indexes from this machine's pip configuration, so any machine gets the same lock.
set -euo pipefail
cd "$(dirname "$0")/.."

UV_VERSION=0.13.15
PY="${PYTHON:-python3}"
tools="$(mktemp -d)"
trap 'rm -rf "$tools"' EXIT
"$PY" -m venv "$tools/venv"
"$tools/venv/bin/python" -m pip install -q "uv==$UV_VERSION"
uv="$tools/venv/bin/uv"

compile() {
  UV_SYSTEM_CERTS=1 "$uv" pip compile --quiet --no-config \
    --index-url https://pypi.org/simple \
    --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
    --generate-hashes --custom-compile-command "bash scripts/lock.sh" \
    "$@"
}

out=requirements
if [ "${1:-}" = "--check" ]; then
  shift
  out="$tools/locks"
  mkdir "$out"
  cp requirements/dev.lock requirements/runtime.lock "$out/"
fi

same_as_committed() {
  [ "$out" = requirements ] && return 0
  if ! diff -u "requirements/$1" "$out/$1" >&2; then
    echo "lock: requirements/$1 does not match pyproject.toml; run: bash scripts/lock.sh" >&2
    exit 1
  fi
}

# uv keeps the pins already in an output file unless told to upgrade them, so an unchanged
# pyproject.toml gives the same locks. runtime.lock is resolved under the dev.lock just checked or written.
compile pyproject.toml requirements/build.in --extra dev --extra bench \
  --output-file "$out/dev.lock" "$@"
same_as_committed dev.lock
compile pyproject.toml requirements/build.in --constraint requirements/dev.lock \
  --output-file "$out/runtime.lock" "$@"
same_as_committed runtime.lock
echo "lock: requirements/dev.lock ($(grep -c '^[a-z0-9]' "$out/dev.lock") packages) and" \
  "requirements/runtime.lock ($(grep -c '^[a-z0-9]' "$out/runtime.lock") packages) match pyproject.toml"
