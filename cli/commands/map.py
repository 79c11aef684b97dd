"""`harpia map check FILE`: validate a map and print what it holds."""

from __future__ import annotations

import json

from harpia.schemas.geo import resolve_map
from harpia.services.mesh.argparsing import ArgParser, guarded, print_json


def main(argv: list[str], prog: str) -> int:
    ap = ArgParser(prog=prog, description="validate a Harpia map (GeoJSON)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    chk = sub.add_parser("check", help="validate a map file and print a summary")
    chk.add_argument("file", help="a map file, or a shipped map name (farm, campus, campus_field)")
    chk.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    args = ap.parse_args(argv)

    def body() -> int:
        m = resolve_map(args.file)
        s = m.summary()
        if args.json:
            print_json(s)
        else:
            print(f"map {s['name']!r}: ok")
            print(f"  size   {s['size_m'][0]:.0f} m x {s['size_m'][1]:.0f} m, origin {s['origin']}")
            print(f"  bases  {len(s['bases'])}: {', '.join(s['bases'])}")
            print(f"  regions {len(s['regions'])}: {', '.join(s['regions'])}")
            print(f"  no-fly zones {len(s['nfz'])}: {', '.join(s['nfz'])}")
            print(f"  region areas (m2): {json.dumps(s['region_area_m2'])}")
        return 0

    return guarded(f"{prog} check", body)
