#!/usr/bin/env bash
# Regenerates the golden recordings of tests/golden/ (run from the project root, in the venv).
# A change that alters behaviour regenerates them on purpose, in its own commit.
set -euo pipefail
out=$(mktemp -d)
run() { harpia run --map campus --mission "tests/missions/$1.json" --health "$2" --seed 0 --out "$out" --json --quiet >/dev/null
        cp "$out/$3" "tests/golden/$4.mcap"; echo "tests/golden/$4.mcap"; }
run campus_2goals 1.0 campus2-h1-s0.mcap campus_2goals_h1.0
run campus_6goals 0.5 campus6-h0.5-s0.mcap campus_6goals_h0.5
run campus_goal_changes 1.0 campus_changes-h1-s0.mcap campus_goal_changes_h1.0
rm -rf "$out"
