#!/usr/bin/env bash
# mypy --strict over the whole tree. The import namespace harpia.* is mapped onto top-level folders
# by setuptools' package-dir, which mypy cannot follow, so this builds a link tree that mirrors the
# installed layout (harpia/schemas -> schemas/, ...) and checks that.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
mkdir -p "$tree/harpia"
for f in "$root"/cli/*.py; do ln -s "$f" "$tree/harpia/$(basename "$f")"; done
ln -s "$root/cli/commands" "$tree/harpia/commands"
for d in schemas services replay deploy maps pddl bench; do ln -s "$root/$d" "$tree/harpia/$d"; done
ln -s "$root/tests/support" "$tree/harpia/testing"
cd "$tree"
exec "${MYPY:-mypy}" --strict --ignore-missing-imports --no-incremental --explicit-package-bases -p harpia "$@"
