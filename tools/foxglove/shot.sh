#!/usr/bin/env bash
# Screenshot of a recording in Foxglove Studio's core, framed on the flown area at the end of the
# mission (run from the project root, in the venv; `npm ci --prefix tools/foxglove` first).
#   tools/foxglove/shot.sh RECORDING.mcap OUT.png [extra shot.mjs options]
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: tools/foxglove/shot.sh RECORDING.mcap OUT.png [options]" >&2; exit 2; }
here=$(dirname "$0")
read -r center zoom end < <(python "$here/view.py" "$1" --panel-px 700)
node "$here/shot.mjs" "$1" "$2" --center "$center" --zoom "$((zoom - 1))" --time "$end" "${@:3}"
