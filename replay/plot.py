"""`harpia replay FILE --plot OUT.png`: a quick look at a mission without a viewer.

The map (boundary, no-fly zones, regions, bases), the routes the mission asked for, the flown
track, and the battery over simulated time — all read back from the recording itself (its
`map` metadata and its messages). Needs matplotlib (`pip install 'harpia[bench]'`).
"""

from __future__ import annotations

import json
from typing import Any

import msgspec
from harpia.replay.reader import Recording
from harpia.schemas.errors import InputError
from harpia.schemas.geo import map_from_geojson
from harpia.schemas.topics import PATHS_REPLY, VEHICLE_TELEMETRY
from harpia.services.mesh.outpaths import atomic_path


def plot(rec: Recording, out: str) -> str:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("--plot needs matplotlib: pip install 'harpia[bench]'") from None
    meta = rec.metadata.get("map", {})
    raw = meta.get("geojson") or next((v for v in meta.values() if v.lstrip().startswith("{")), "")
    if not raw:
        raise InputError(f"{rec.path}: no map metadata to draw")
    fmap = map_from_geojson(json.loads(raw), "recording")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.2, 1]})
    x, y = fmap.boundary.exterior.xy
    ax.plot(x, y, color="grey", linewidth=1)
    for z in fmap.nfz.values():
        ax.fill(*z.exterior.xy, color="red", alpha=0.35, linewidth=0)
    for name, r in fmap.regions.items():
        ax.fill(*r.exterior.xy, color="green", alpha=0.25, linewidth=0)
        c = r.representative_point()
        ax.annotate(name.replace("region_", "r"), (c.x, c.y), fontsize=7, ha="center")
    for name, (bx_, by_) in fmap.bases.items():
        ax.plot(bx_, by_, "s", color="navy", markersize=6)
        ax.annotate(name, (bx_, by_), fontsize=7, xytext=(4, 4), textcoords="offset points")
    track: list[tuple[float, float]] = []
    battery: list[tuple[float, float]] = []
    for m in rec.messages:
        if m.topic == VEHICLE_TELEMETRY and b'"telemetry"' in m.payload[:20]:
            d: dict[str, Any] = msgspec.json.decode(m.payload)
            track.append(fmap.to_local(d["lon"], d["lat"]))
            battery.append((d["t"] / 60.0, d["battery_pct"]))
        elif m.topic == PATHS_REPLY:
            d = msgspec.json.decode(m.payload)
            if d.get("ok") and d.get("waypoints"):
                pts = [fmap.to_local(w["lon"], w["lat"]) for w in d["waypoints"]]
                ax.plot(*zip(*pts, strict=True), color="orange", linewidth=0.8, alpha=0.8)
    if track:
        ax.plot(*zip(*track, strict=True), color="black", linewidth=1.2, label="flown track")
    ax.set_aspect("equal")
    ax.set_title(f"{fmap.name}: routes (orange), track (black)")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    if battery:
        bx.plot(*zip(*battery, strict=True), color="navy")
    bx.axhline(5.0, color="red", linestyle="--", linewidth=1)
    bx.axhline(20.0, color="orange", linestyle=":", linewidth=1)
    bx.set(xlabel="simulated time (min)", ylabel="battery (%)", ylim=(0, 102), title="Battery")
    fig.tight_layout()
    try:
        fmt = _format(out)
        # A temporary file then a rename: a full disk leaves no half-drawn PNG behind.
        with atomic_path("--plot", out, parents=False) as tmp:
            fig.savefig(tmp, dpi=100, format=fmt)
    finally:
        plt.close(fig)
    return out


def _format(out: str) -> str:
    """The image format savefig would take from `out`'s extension (the temporary name's is not
    the target's when the target is a device such as /dev/stdout); unknown: InputError."""
    from matplotlib.figure import Figure

    ext = out.rpartition(".")[2].lower() if "." in out.rpartition("/")[2] else "png"
    if ext not in Figure().canvas.get_supported_filetypes():
        raise InputError(f"--plot {out}: unknown image format {ext!r} (png, svg, pdf, ...)")
    return ext
