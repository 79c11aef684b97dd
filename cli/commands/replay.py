"""`harpia replay FILE [--json] [--check] [--coverage]`: what a recording holds, per channel.

Prints a table (count, first/last sim time, rate) and says whether the file was truncated.
`--coverage` prints, per coverage goal, the share of its region the photos or the sprayed swath
cover (replay/coverage.py), photos taken, litres sprayed and whether it is achieved (covered
≥ 99 %). `--json` prints one JSON object instead. A bad file exits 2 with one line.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

from harpia.replay.reader import Recording, read_recording
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json
from harpia.services.mesh.outpaths import atomic_write_text, check_outputs

# Metadata values longer than this (the map's GeoJSON, the mission text) are summarised.
_SHORT = 120


def channel_table(rec: Recording) -> list[dict[str, Any]]:
    rows: dict[str, dict[str, Any]] = {}
    for r in rec.messages:
        row = rows.get(r.key)
        if row is None:
            row = rows[r.key] = {"key": r.key, "topic": r.topic, "count": 0, "first_s": r.t, "last_s": r.t}
        row["count"] += 1
        row["first_s"] = min(row["first_s"], r.t)
        row["last_s"] = max(row["last_s"], r.t)
    for key in rec.channels:  # channels declared but never written still show, with 0
        rows.setdefault(
            key,
            {
                "key": key,
                "topic": rec.channels[key].metadata.get("topic", ""),
                "count": 0,
                "first_s": 0.0,
                "last_s": 0.0,
            },
        )
    for row in rows.values():
        span = row["last_s"] - row["first_s"]
        row["rate_hz"] = round((row["count"] - 1) / span, 3) if row["count"] > 1 and span > 0 else 0.0
    return sorted(rows.values(), key=lambda x: str(x["key"]))


def summary(rec: Recording) -> dict[str, Any]:
    meta = {
        name: {k: (v if len(v) <= _SHORT else f"<{len(v)} chars>") for k, v in rec.metadata[name].items()}
        for name in sorted(rec.metadata)
    }
    times = [r.t for r in rec.messages]
    return {
        "file": rec.path,
        "complete": rec.complete,
        "truncation": rec.truncation,
        "messages": len(rec.messages),
        "start_s": min(times) if times else 0.0,
        "end_s": max(times) if times else 0.0,
        "uavs": rec.uavs(),
        "metadata": meta,
        "channels": channel_table(rec),
    }


def print_table(s: dict[str, Any]) -> None:
    head = s["metadata"].get("harpia", {})
    mapname = s["metadata"].get("map", {}).get("name", "-")
    print(
        f"{s['file']}: {s['messages']} messages, sim time {s['start_s']:.3f}-{s['end_s']:.3f} s, "
        f"map {mapname}, seed {head.get('seed', '-')}, harpia {head.get('version', '-')}"
    )
    if not s["complete"]:
        print(f"TRUNCATED: the file has no summary ({s['truncation']}); read up to the last complete chunk")
    w = max([len(c["key"]) for c in s["channels"]] + [7])
    print(f"{'channel':<{w}}  {'count':>8}  {'first_s':>10}  {'last_s':>10}  {'rate_hz':>9}")
    for c in s["channels"]:
        print(f"{c['key']:<{w}}  {c['count']:>8}  {c['first_s']:>10.3f}  {c['last_s']:>10.3f}  {c['rate_hz']:>9.3f}")


def coverage(rec: Recording, as_json: bool) -> int:
    from harpia.replay.coverage import ACHIEVED, coverage_report, format_table

    rows = coverage_report(rec)
    if as_json:
        print_json(
            {
                "file": rec.path,
                "complete": rec.complete,
                "threshold": ACHIEVED,
                "goals": [r.as_dict() for r in rows],
            }
        )
        return 0
    done = sum(r.achieved for r in rows)
    print(f"{rec.path}: {len(rows)} coverage goals, {done} achieved (covered >= {ACHIEVED:.0%})")
    if not rec.complete:
        print(f"TRUNCATED: the file has no summary ({rec.truncation}); read up to the last complete chunk")
    if rows:
        print("\n".join(format_table(rows)))
    return 0


def main(argv: Sequence[str] | None = None, prog: str = "harpia replay") -> int:
    ap = ArgParser(prog=prog, description="what a recording holds; --check re-runs the service cores on it")
    ap.add_argument("file", help="an MCAP recording")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--check", action="store_true", help="re-run every service core on its recorded inputs")
    ap.add_argument(
        "--exact", action="store_true", help="with --check: compare floats exactly even in another environment"
    )
    ap.add_argument(
        "--tolerance",
        type=float,
        default=None,
        metavar="R",
        help="with --check: compare floats within relative tolerance R (default exact in the recording's "
        "environment, 1e-9 elsewhere)",
    )
    ap.add_argument("--plot", default="", metavar="OUT.png", help="draw map, routes, track and battery")
    ap.add_argument(
        "--foxglove-layout", default="", metavar="OUT.json", help="write a Foxglove/Lichtblick layout for this file"
    )
    ap.add_argument(
        "--coverage",
        action="store_true",
        help="per coverage goal: share of the region covered, photos, litres, achieved (>= 99 %%)",
    )
    args = ap.parse_args(argv)
    if args.coverage and (args.check or args.plot or args.foxglove_layout):
        ap.error("--coverage excludes --check, --plot and --foxglove-layout")
    if (args.exact or args.tolerance is not None) and not args.check:
        ap.error("--exact and --tolerance go with --check")
    if args.exact and args.tolerance is not None:
        ap.error("--exact and --tolerance exclude each other")

    def body() -> int:
        # Into an existing folder only, as ever (a typo in the folder is not silently made).
        check_outputs(args, files=["--plot", "--foxglove-layout"], parents=False)
        rec = read_recording(args.file)  # bad file: InputError -> exit 2, one line
        if args.check:
            from harpia.replay.check import run_check

            return run_check(args.file, exact=args.exact, tolerance=args.tolerance)
        if args.foxglove_layout:
            from harpia.replay.layout import for_recording

            text = json.dumps(for_recording(rec), indent=2) + "\n"
            atomic_write_text("--foxglove-layout", args.foxglove_layout, text, parents=False)
            print(f"wrote {args.foxglove_layout}")
            return 0
        if args.plot:
            from harpia.replay.plot import plot

            print(f"wrote {plot(rec, args.plot)}")
            return 0
        if args.coverage:
            return coverage(rec, args.json)
        s = summary(rec)
        if args.json:
            print_json(s)
        else:
            print_table(s)
        return 0

    return int(guarded(prog, body))


if __name__ == "__main__":
    sys.exit(main())
