"""Long flights in pieces: a route cut into chunks of bounded length along its own segments.

Fault detection learns the battery's real rate from telemetry, but between actions only; a long
first leg at low health can drain the battery past the point of no return before the first
question is asked (measured: a 3.2 km first leg at health 0.5 landed short of any base at 3 %).
The mission manager flies long transit and survey routes chunk by chunk and asks again between
chunks. Cut points lie on the route's own segments, so every chunk is as collision-free as the
route it comes from.
"""

from __future__ import annotations

import math
from itertools import pairwise

from harpia.schemas import motion
from harpia.schemas.base import GeoPoint
from harpia.schemas.geo import FarmMap

CHUNK_M = motion.PIECE_M  # the planners count a stop at the end of each piece (schemas/motion.py)


def route_length(fmap: FarmMap, wps: list[GeoPoint]) -> float:
    pts = [fmap.to_local(p.lon, p.lat) for p in wps]
    return sum(math.dist(a, b) for a, b in pairwise(pts))


def split_route(fmap: FarmMap, wps: list[GeoPoint], chunk_m: float = CHUNK_M) -> list[list[GeoPoint]]:
    """Consecutive pieces of at most ~chunk_m each; the last point of one is the first of the next.
    A route shorter than 1.5 chunks stays whole (a short tail is not worth a question)."""
    return [p for p, _ in split_flagged(fmap, wps, [], chunk_m)]


def split_flagged(
    fmap: FarmMap, wps: list[GeoPoint], flags: list[bool], chunk_m: float = CHUNK_M
) -> list[tuple[list[GeoPoint], list[bool]]]:
    """split_route, with per-segment flags (the payload's `working`) cut along: both parts of a
    cut segment keep its flag. Empty flags stay empty (the payload works everywhere)."""
    pts = [fmap.to_local(p.lon, p.lat) for p in wps]
    total = sum(math.dist(a, b) for a, b in pairwise(pts))
    if len(wps) < 2 or total <= 1.5 * chunk_m:
        return [(list(wps), list(flags))]
    n = math.ceil(total / chunk_m)
    step = total / n
    out: list[tuple[list[GeoPoint], list[bool]]] = []
    cur: list[GeoPoint] = [wps[0]]
    cur_f: list[bool] = []
    done = 0.0  # length flown up to pts[i]
    target = step
    for i in range(len(pts) - 1):
        a, b = pts[i], pts[i + 1]
        seg = math.dist(a, b)
        flag = [flags[i]] if i < len(flags) else []
        while seg > 0 and target < done + seg - 1e-6 and len(out) < n - 1:
            f = (target - done) / seg
            x, y = a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
            lon, lat = fmap.to_wgs84(x, y)
            cut = GeoPoint(lon=lon, lat=lat)
            cur.append(cut)
            out.append((cur, cur_f + flag))
            cur, cur_f = [cut], []
            target += step
        cur.append(wps[i + 1])
        cur_f += flag
        done += seg
    out.append((cur, cur_f))
    return out
