"""`harpia replay FILE --plot OUT.png`: a quick look at a mission without a viewer.

The map (boundary, no-fly zones, regions, bases), the routes the mission asked for, the flown
track, the area the photos and the sprayer covered (each goal's share beside its region's name,
replay/coverage.py), and the battery over simulated time — all read back from the recording
itself (its `map` metadata and its messages). Needs matplotlib (`pip install 'harpia[bench]'`).
"""

from __future__ import annotations

from typing import Any

import msgspec
import shapely
from harpia.replay.coverage import feed_recording, percent, recording_map
from harpia.replay.reader import Recording
from harpia.schemas.errors import InputError
from harpia.schemas.topics import PATHS_REPLY, VEHICLE_TELEMETRY
from harpia.services.mesh.outpaths import atomic_path
from shapely.geometry.base import BaseGeometry

# Covered areas: photos in blue, spray in purple (one shade per agent, in the agents' order).
_PHOTO_COLOUR = "#1e88e5"
_SPRAY_COLOURS = ("#8e24aa", "#d81b60", "#5e35b1", "#6d4c41")


def plot(rec: Recording, out: str) -> str:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("--plot needs matplotlib: pip install 'harpia[bench]'") from None
    fmap = recording_map(rec)
    covered: list[tuple[str, str, str, BaseGeometry]] = []
    shares: dict[str, list[str]] = {}
    try:
        feed = feed_recording(rec, fmap)
        covered = [(u, str(k), a, g) for u, k, a, g in feed.geometries()]
        for goal in feed.report():
            shares.setdefault(goal.region, []).append(f"{goal.agent or 'img'} {percent(goal.covered):.1f}%")
        cover_note = "covered (blue photos, purple spray)"
    except InputError:
        # A quick look still draws what it can read; `--coverage` names the fault.
        cover_note = "covered: not readable"
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5.5), gridspec_kw={"width_ratios": [1.2, 1]})
    x, y = fmap.boundary.exterior.xy
    ax.plot(x, y, color="grey", linewidth=1)
    for r in fmap.regions.values():
        ax.fill(*r.exterior.xy, color="green", alpha=0.25, linewidth=0)
    agents = sorted({a for _, kind, a, _ in covered if kind == "pulverize"})
    for _, kind, agent, geom in covered:
        colour = _PHOTO_COLOUR if kind == "take_image" else _SPRAY_COLOURS[agents.index(agent) % len(_SPRAY_COLOURS)]
        _fill(ax, geom, facecolor=colour, alpha=0.35, linewidth=0)
    for z in fmap.nfz.values():  # over the covered area: a zone flown over must still show
        ax.fill(*z.exterior.xy, color="red", alpha=0.35, linewidth=0)
    for name, r in fmap.regions.items():
        c = r.representative_point()
        label = "\n".join([name.replace("region_", "r"), *shares.get(name, [])])
        ax.annotate(label, (c.x, c.y), fontsize=7, ha="center", va="center")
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
    ax.set_title(f"{fmap.name}\nroutes (orange), track (black), {cover_note}", fontsize=9)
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


def _fill(ax: Any, geom: BaseGeometry, **style: Any) -> None:
    """Fill a (multi)polygon, holes left open: rings oriented so that the non-zero rule that
    matplotlib fills by leaves a hole where the covered area has one."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path

    for poly in shapely.get_parts(shapely.orient_polygons(geom)).tolist():
        if poly.geom_type != "Polygon" or poly.is_empty:
            continue
        rings = [poly.exterior, *poly.interiors]
        path = Path.make_compound_path(*(Path(list(ring.coords), closed=True) for ring in rings))
        ax.add_patch(PathPatch(path, **style))


def _format(out: str) -> str:
    """The image format savefig would take from `out`'s extension (the temporary name's is not
    the target's when the target is a device such as /dev/stdout); unknown: InputError."""
    from matplotlib.figure import Figure

    ext = out.rpartition(".")[2].lower() if "." in out.rpartition("/")[2] else "png"
    if ext not in Figure().canvas.get_supported_filetypes():
        raise InputError(f"--plot {out}: unknown image format {ext!r} (png, svg, pdf, ...)")
    return ext
