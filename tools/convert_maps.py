"""One-off conversion of the original Harpia's mapa.json into Harpia GeoJSON maps (maps/*.geojson).

Run from the project root: python tools/convert_maps.py ../shared/reference/harpia/mapa.json
The reference data is input material only; nothing reads it at run time.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import shapely
from harpia.schemas.frame import EnuFrame
from shapely.geometry import Point, Polygon

OUT = {0: "farm", 1: "campus", 2: "campus_field"}
MARGIN_M = 150.0


def closed(ring: list[list[float]]) -> list[list[float]]:
    pts = [[round(p[0], 7), round(p[1], 7)] for p in ring]
    return [*pts, pts[0]]


def feature(kind: str, name: str, geometry: dict[str, object]) -> dict[str, object]:
    return {"type": "Feature", "properties": {"kind": kind, "name": name}, "geometry": geometry}


def main(src: str) -> None:
    with open(src) as src_file:
        maps = json.load(src_file)
    for m in maps:
        feats = []
        lonlat = []
        for b in m["bases"]:
            c = [round(b["center"][0], 7), round(b["center"][1], 7)]
            feats.append(feature("base", b["name"], {"type": "Point", "coordinates": c}))
            lonlat.append(c)
        for kind, key in (("region", "roi"), ("nfz", "nfz")):
            for a in m[key]:
                ring = closed(a["geo_points"])
                if Polygon(ring).exterior.is_ccw is False:
                    ring = ring[::-1]  # RFC 7946: exterior rings counter-clockwise
                feats.append(feature(kind, a["name"], {"type": "Polygon", "coordinates": [ring]}))
                lonlat.extend(ring)
        arr = np.array(lonlat)
        frame = EnuFrame(float((arr[:, 0].min() + arr[:, 0].max()) / 2), float((arr[:, 1].min() + arr[:, 1].max()) / 2))
        x, y = frame.to_local_arrays(arr[:, 0], arr[:, 1])
        hull = shapely.convex_hull(shapely.MultiPoint([Point(a, b) for a, b in zip(x, y, strict=False)]))
        fence = hull.buffer(MARGIN_M, quad_segs=2)
        ex, ny = np.array(fence.exterior.coords).T
        blon, blat = frame.to_wgs84_arrays(ex, ny)
        ring = [[round(a, 7), round(b, 7)] for a, b in zip(blon.tolist(), blat.tolist(), strict=False)]
        ring[-1] = ring[0]
        if Polygon(ring).exterior.is_ccw is False:
            ring = ring[::-1]
        feats.insert(0, feature("boundary", "boundary", {"type": "Polygon", "coordinates": [ring]}))
        doc = {"type": "FeatureCollection", "name": m["name"], "features": feats}
        with open(f"maps/{OUT[m['id']]}.geojson", "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
        print(OUT[m["id"]], len(feats), "features")


if __name__ == "__main__":
    main(sys.argv[1])
