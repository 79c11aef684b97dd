#!/usr/bin/env bash
# Refreshes the dependency lock on purpose, then proves it: a fresh venv from the new lock, the
# golden recordings regenerated in it, the whole test suite run in it.
#
#   tools/lock.sh            newest releases allowed by pyproject.toml's ranges
#   tools/lock.sh --keep     re-lock the versions already locked (after adding a dependency)
#
# The locks are requirements files with hashes that plain pip installs (`pip install
# --require-hashes -r requirements.lock`), so a user needs nothing but Python 3.11; uv is used
# here only to resolve them (one universal resolution for every platform, hashes of every
# wheel), installed into a throw-away venv. Review `git diff` and commit the locks and the
# goldens together: the goldens' `environment` metadata then names the locked versions.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/uv" && "$tmp/uv/bin/pip" install -q uv
uv=("$tmp/uv/bin/uv" pip compile --universal --python-version 3.11 --generate-hashes --quiet)
keep=()
if [ "${1:-}" = "--keep" ]; then
  cp requirements-test.lock "$tmp/old.lock"
  keep=(-c "$tmp/old.lock")
fi
"${uv[@]}" pyproject.toml --extra test "${keep[@]}" -o requirements-test.lock \
  --custom-compile-command "tools/lock.sh"
# The runtime lock is the test lock's subset: the same versions, so the demo flies what CI tested.
"${uv[@]}" pyproject.toml -c requirements-test.lock -o requirements.lock --custom-compile-command "tools/lock.sh"
# uv annotates each pin with the constraint files it came through; those are temporary paths
# here (the old lock, the test lock), so drop them: a re-lock with the same versions then leaves
# the files byte for byte unchanged.
sed -i -E '/^    #   -c /d' requirements-test.lock requirements.lock
rm -rf .venv
python3 -m venv .venv
.venv/bin/pip install -q --require-hashes -r requirements-test.lock
.venv/bin/pip install -q --no-deps -e .
PATH="$PWD/.venv/bin:$PATH" tools/make_golden.sh
.venv/bin/python -m pytest tests
