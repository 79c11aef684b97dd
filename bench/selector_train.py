"""`python -m harpia.bench.selector_train`: label routes with the paper's eqs. 13–16, train the
KNN selector (K = 3) and write the model (services/paths/selector.json) and its report
(docs/bench/selector.md).

Samples: every pair of bases and regions of the shipped maps plus random free pairs on them,
each at battery 20, 40, 60, 80 and 100 %. For each pair the three planners (HGA, RRT, PFP) run
three times; per planner: t (planning time: median CPU time, rounded to 1 ms so that instant
answers tie), r (eq. 15: route length / straight distance), l (length), q (waypoints),
a = b · r (eq. 14, b = battery / 100). Each variable is min-max normalised over the data set (eq. 16) and the
label is the planner with the lowest fitness â + t̂ + r̂ + l̂ + q̂ (eq. 13); ties go to the first
of HGA, RRT, PFP, a planner without a route never wins. Pairs (with all their battery levels)
are split 75/25 into training and held-out sets; the shipped model holds the training set.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from harpia.bench.report import header
from harpia.schemas.geo import resolve_map
from harpia.schemas.routing import visgraph
from harpia.schemas.routing.collision import collision_model
from harpia.schemas.routing.route import Route
from harpia.services import paths as paths_package
from harpia.services.mesh.outpaths import atomic_write_text, parse_check
from harpia.services.paths import planners
from harpia.services.paths.selector import features, model_from_dict
from harpia.services.paths.selector_file import MODEL_FILE

PLANNERS = ("hga", "rrt", "pfp")
BATTERY = (20.0, 40.0, 60.0, 80.0, 100.0)
MAPS = ("farm", "campus", "campus_field")
REPO = Path(__file__).resolve().parent.parent  # bench/ -> the project root
# The shipped model lives with the paths service, which reads it (services/paths/selector_file.py).
SHIPPED = Path(paths_package.__file__).with_name(MODEL_FILE)
PAPER = {"hga": 1.00, "rrt": 0.95, "pfp": 0.96}


def pairs_for(
    name: str, n_random: int, rng: np.random.Generator
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    fmap = resolve_map(name)
    cm = collision_model(fmap)
    names = fmap.names()
    out = [(fmap.location(a), fmap.location(b)) for i, a in enumerate(names) for b in names[i + 1 :]]
    minx, miny, maxx, maxy = fmap.boundary.bounds
    while n_random > 0:
        p = (float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)))
        q = (float(rng.uniform(minx, maxx)), float(rng.uniform(miny, maxy)))
        if cm.point_ok(p) and cm.point_ok(q):
            out.append((p, q))
            n_random -= 1
    return out


def run_planners(n_random: int, seed: int, log: Any, repeats: int = 3) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    for name in MAPS:
        cm = collision_model(resolve_map(name))
        visgraph.graph_for(cm)
        for pi, (o, d) in enumerate(pairs_for(name, n_random, rng)):
            row: dict[str, Any] = {"map": name, "pair": f"{name}/{pi}", "o": o, "d": d, "crossed": cm.crossings(o, d)}
            row["straight"] = math.dist(o, d)
            row["optimum"] = visgraph.shortest_length(cm, o, d)
            for pl in PLANNERS:
                # t: the median CPU time of `repeats` identical runs (same seed, same route): the
                # process's own CPU clock is less disturbed by other jobs than the wall clock.
                cpu, wall = [], []
                for _ in range(repeats):
                    c0, w0 = time.process_time(), time.perf_counter()
                    r = planners.run(pl, cm, o, d, np.random.default_rng(seed + pi))
                    cpu.append(time.process_time() - c0)
                    wall.append(time.perf_counter() - w0)
                if isinstance(r, Route):
                    t = float(np.median(cpu))
                    row[pl] = {"t": round(t, 3), "l": r.length_m, "q": len(r.points), "wall": float(np.median(wall))}
                else:
                    row[pl] = None
            rows.append(row)
        print(f"[train] {name}: {sum(1 for r in rows if r['map'] == name)} pairs", file=log, flush=True)
    return rows


def label(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Eqs. 13–16 over every (pair, battery, planner) of the data set."""
    recs = []
    for row in rows:
        for b in BATTERY:
            for pl in PLANNERS:
                v = row[pl]
                if v is None:
                    continue
                r = v["l"] / max(row["straight"], 1e-9)
                recs.append((row["pair"], b, pl, {"a": b / 100.0 * r, "t": v["t"], "r": r, "l": v["l"], "q": v["q"]}))
    lo = {k: min(x[3][k] for x in recs) for k in "atrlq"}
    hi = {k: max(x[3][k] for x in recs) for k in "atrlq"}

    def norm(k: str, v: float) -> float:
        return 0.0 if hi[k] == lo[k] else (v - lo[k]) / (hi[k] - lo[k])

    fit: dict[tuple[str, float], dict[str, float]] = {}
    for pair, b, pl, v in recs:
        fit.setdefault((pair, b), {})[pl] = sum(norm(k, v[k]) for k in "atrlq")
    out = []
    by_pair = {row["pair"]: row for row in rows}
    for (pair, b), f in fit.items():
        best = min(f.values())
        lab = next(pl for pl in PLANNERS if pl in f and f[pl] <= best + 1e-12)
        row = by_pair[pair]
        out.append({"pair": pair, "battery": b, "x": [row["crossed"], row["straight"], b], "label": lab, "fit": f})
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harpia.bench.selector_train")
    ap.add_argument("--random-pairs", type=int, default=30, help="random free pairs per shipped map")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3, help="runs per planner and pair (t = median CPU time)")
    ap.add_argument("--out", default=str(SHIPPED))
    ap.add_argument("--report", default=str(REPO / "docs" / "bench" / "selector.md"))
    args = ap.parse_args(argv)
    parse_check(ap, args, files=["--out", "--report"])  # before the minutes of training
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.preprocessing import StandardScaler

    t_start = time.perf_counter()
    rows = run_planners(args.random_pairs, args.seed, sys.stderr, args.repeats)
    data = label(rows)
    pairs = sorted({d["pair"] for d in data})
    rng = np.random.default_rng(args.seed)
    test_pairs = set(rng.choice(pairs, size=max(1, len(pairs) // 4), replace=False).tolist())
    train = [d for d in data if d["pair"] not in test_pairs]
    test = [d for d in data if d["pair"] in test_pairs]
    xtr = np.array([d["x"] for d in train], dtype=np.float64)
    ytr = [d["label"] for d in train]
    xte = np.array([d["x"] for d in test], dtype=np.float64)
    yte = [d["label"] for d in test]
    scaler = StandardScaler().fit(xtr)
    scale = np.where(scaler.scale_ > 0, scaler.scale_, 1.0)
    knn = KNeighborsClassifier(n_neighbors=3).fit((xtr - scaler.mean_) / scale, ytr)
    pred = knn.predict((xte - scaler.mean_) / scale)
    classes = [c for c in PLANNERS if c in set(ytr)]
    doc = {
        "k": 3,
        "features": ["zones_crossed", "straight_m", "battery_pct"],
        "classes": classes,
        "scaler": {"mean": scaler.mean_.tolist(), "scale": scale.tolist()},
        "points": xtr.tolist(),
        "labels": ytr,
        "trained_by": "python -m harpia.bench.selector_train " + " ".join(argv or sys.argv[1:]),
    }
    # Labels come from measured CPU times, so a retrain need not give the shipped model: the report
    # says whether this run's model is the one in selector.json (read before --out may replace it).
    shipped_path = SHIPPED
    shipped = json.loads(shipped_path.read_text()) if shipped_path.exists() else None
    same = shipped is not None and shipped["points"] == doc["points"] and shipped["labels"] == doc["labels"]
    shipped_note = (
        "identical to" if same else ("different from" if shipped is not None else "not comparable to (absent)")
    ) + f" the shipped {shipped_path.relative_to(REPO)} (its training points and labels)"
    model = model_from_dict(doc)
    ours = [model.predict(x) for x in xte]
    agree = float(np.mean([a == b for a, b in zip(ours, pred, strict=True)])) if len(pred) else 1.0
    atomic_write_text("--out", args.out, dump_model(doc))
    # Query time of the shipped rule, features included.
    cm = collision_model(resolve_map("campus"))
    fmap = cm.fmap
    o, d = fmap.location("base_1"), fmap.location("region_3")
    t0 = time.perf_counter()
    for _ in range(200):
        model.predict(features(cm, o, d, 80.0))
    q_ms = (time.perf_counter() - t0) / 200 * 1e3
    write_report(
        Path(args.report),
        rows,
        data,
        test,
        yte,
        list(pred),
        classes,
        agree,
        q_ms,
        time.perf_counter() - t_start,
        args,
        shipped_note=shipped_note,
        argv=list(sys.argv[1:] if argv is None else argv),
    )
    print(f"[train] wrote {args.out} and {args.report}", file=sys.stderr)
    return 0


def dump_model(doc: dict[str, Any]) -> str:
    """JSON with one training point per line (readable diffs when the model is retrained)."""
    head = {k: v for k, v in doc.items() if k not in ("points", "labels")}
    lines = ["{"] + [f"  {json.dumps(k)}: {json.dumps(v)}," for k, v in head.items()]
    pts = ",\n".join(f"    {json.dumps(p)}" for p in doc["points"])
    labs = ",\n".join(f"    {json.dumps(x)}" for x in doc["labels"])
    lines += [f'  "points": [\n{pts}\n  ],', f'  "labels": [\n{labs}\n  ]', "}"]
    text = "\n".join(lines) + "\n"
    assert json.loads(text) == doc
    return text


def write_report(
    path: Path,
    rows: list[dict[str, Any]],
    data: list[dict[str, Any]],
    test: list[dict[str, Any]],
    yte: list[str],
    pred: list[str],
    classes: list[str],
    agree: float,
    q_ms: float,
    total_s: float,
    args: Any,
    shipped_note: str = "",
    argv: Sequence[str] = (),
) -> None:
    from sklearn.metrics import confusion_matrix

    cmd = ["python", "-m", "harpia.bench.selector_train", *argv]
    lines = [header("Planner selector (KNN, K = 3): training report", cmd), f"The run took {total_s:.0f} s."]
    if shipped_note:
        lines.append(f"The model trained in this run is {shipped_note}.")
    lines += [""]
    lines += [
        f"- {len(rows)} origin/destination pairs on the shipped maps ({', '.join(MAPS)}: every base/region pair plus "
        f"{args.random_pairs} random free pairs each) x {len(BATTERY)} battery levels = {len(data)} samples.",
        f"- held out: {len(test)} samples ({len({d['pair'] for d in test})} pairs, never seen in training).",
        "- labels: eqs. 13–16 of the paper (fitness = â + t̂ + r̂ + l̂ + q̂, min-max normalised; a = b·r).",
        "- features: zones crossed by the straight line, straight distance, battery; standardised.",
        "",
    ]
    counts = {c: sum(1 for d in data if d["label"] == c) for c in PLANNERS}
    lines += ["Labels in the whole data set: " + ", ".join(f"{c} {n}" for c, n in counts.items()), ""]
    # The paper's column is quoted from it (its own data), not measured here.
    lines += ["| class | held-out samples | accuracy (recall) | paper (quoted) |", "|---|---|---|---|"]
    for c in PLANNERS:
        n = sum(1 for y in yte if y == c)
        acc = sum(1 for y, p in zip(yte, pred, strict=True) if y == c and p == c) / n if n else float("nan")
        lines.append(f"| {c} | {n} | {acc:.1%} | {PAPER[c]:.0%} |" if n else f"| {c} | 0 | – | {PAPER[c]:.0%} |")
    overall = float(np.mean([y == p for y, p in zip(yte, pred, strict=True)])) if yte else float("nan")
    lines += ["", f"Overall held-out accuracy: {overall:.1%}.", ""]
    cm = confusion_matrix(yte, pred, labels=list(PLANNERS))
    lines += [
        "Confusion matrix (rows: label, columns: prediction):",
        "",
        "| | " + " | ".join(PLANNERS) + " |",
        "|---" * (len(PLANNERS) + 1) + "|",
    ]
    for c, r in zip(PLANNERS, cm, strict=True):
        lines.append(f"| {c} | " + " | ".join(str(int(v)) for v in r) + " |")
    # What the choice buys on the held-out samples: distance and planning time per policy.
    by_pair = {r["pair"]: r for r in rows}
    lines += [
        "",
        "Effect on the held-out samples (sum over samples; a planner without a route adds the optimum and is counted):",
        "",
        "| policy | length / optimum | planning time (s) | no route |",
        "|---|---|---|---|",
    ]
    policies = {f"always {c}": [c] * len(test) for c in PLANNERS}
    policies["auto (selector)"] = pred
    policies["oracle (labels)"] = yte
    for name, choice in policies.items():
        tl = topt = tt = 0.0
        miss = 0
        for d, c in zip(test, choice, strict=True):
            row = by_pair[d["pair"]]
            v = row[c]
            topt += row["optimum"]
            if v is None:
                miss += 1
                tl += row["optimum"]
            else:
                tl += v["l"]
                tt += v["wall"]
        lines.append(f"| {name} | {tl / topt:.4f} | {tt:.2f} | {miss} |")
    lines += [
        "",
        f"The shipped rule (numpy vote) agrees with scikit-learn's KNeighborsClassifier on {agree:.1%} of "
        f"the held-out samples; a query (features + vote) takes {q_ms:.3f} ms.",
        "",
        "Note: t is measured CPU time, so labels near a tie can change from one machine (or load) to another; "
        "the shipped model is the data in selector.json, not a re-run.",
        "",
        "`paper (quoted)`: the accuracies the paper reports on its own data, not measured in this run.",
    ]
    atomic_write_text("--report", str(path), "\n".join(lines) + "\n")


if __name__ == "__main__":
    sys.exit(main())
