#!/usr/bin/env bash
# The goldens replayed in another environment: the locked versions except numpy and shapely
# (older releases by default), in a throw-away venv. `harpia replay --check` must say which
# versions differ, switch to tolerant comparison and pass.
#
#   tools/check_other_env.sh [NUMPY_VERSION [SHAPELY_VERSION]]     (defaults 2.2.6, 2.1.2)
#
# With HARPIA_RECORD_FIXTURE=1 it also flies the 2-goal campus mission there and writes the
# recording to tests/replay/other_env/ (the cross-environment fixture of tests/replay/).
set -euo pipefail
cd "$(dirname "$0")/.."
np=${1:-2.2.6}
sh=${2:-2.1.2}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/v"
# The lock's pins without their hashes (pip checks all hashes or none), numpy and shapely left out.
grep -E '^[a-z0-9]' requirements.lock | sed -e 's/ *\\$//' | grep -v -E '^(numpy|shapely)==' >"$tmp/rest.txt"
"$tmp/v/bin/pip" install -q -r "$tmp/rest.txt" "numpy==$np" "shapely==$sh"
"$tmp/v/bin/pip" install -q --no-deps .
"$tmp/v/bin/python" -c 'import numpy, shapely; print(f"numpy {numpy.__version__}, shapely {shapely.__version__}")'
if [ "${HARPIA_RECORD_FIXTURE:-}" = 1 ]; then
  "$tmp/v/bin/harpia" run --map campus --mission tests/missions/campus_2goals.json --health 1.0 --seed 0 \
    --out "$tmp/run" --json --quiet >/dev/null
  mkdir -p tests/replay/other_env
  cp "$tmp/run/campus2-h1-s0.mcap" "tests/replay/other_env/campus_2goals_h1.0_numpy$np-shapely$sh.mcap"
  echo "wrote tests/replay/other_env/campus_2goals_h1.0_numpy$np-shapely$sh.mcap"
fi
rc=0
for f in tests/golden/*.mcap; do
  echo "== $f"
  "$tmp/v/bin/harpia" replay "$f" --check || rc=1
done
exit $rc
