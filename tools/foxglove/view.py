"""Where the screenshot should look: the centre of the flown area, a zoom that fits it in the
map panel, and the recording's end time. Prints `LAT,LON ZOOM END_S`.

    python tools/foxglove/view.py RECORDING.mcap [--panel-px 900]
"""

from __future__ import annotations

import argparse
import math
import sys

from harpia.replay.reader import read_recording
from harpia.schemas.telemetry import Telemetry


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("--panel-px", type=int, default=900, help="width of the map panel, pixels")
    a = ap.parse_args()
    rec = read_recording(a.recording)
    tele = [m.message for m in rec.select(["vehicle/telemetry"]) if isinstance(m.message, Telemetry)]
    pts = [(t.lat, t.lon) for t in tele]
    if not pts:
        print(f"{a.recording}: no telemetry to frame", file=sys.stderr)
        return 2
    lats, lons = [p[0] for p in pts], [p[1] for p in pts]
    lat, lon = (min(lats) + max(lats)) / 2, (min(lons) + max(lons)) / 2
    # Web-Mercator metres per pixel at zoom z: 156543 * cos(lat) / 2**z; keep a 30 % margin.
    k = math.cos(math.radians(lat))
    span_m = max((max(lons) - min(lons)) * 111_320 * k, (max(lats) - min(lats)) * 110_540, 200.0)
    zoom = math.floor(math.log2(156_543 * k * a.panel_px / (1.3 * span_m)))
    end_s = max(m.log_time_ns for m in rec.select(["vehicle/telemetry"])) / 1e9
    print(f"{lat:.6f},{lon:.6f} {min(zoom, 18)} {end_s:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
