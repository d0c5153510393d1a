#!/usr/bin/env python3
"""Tables of docs/paper-reproduction.md from the summary.json files of
scripts/paper-experiments.sh: per case, the median over seeds and every seed's value."""
import json, statistics, sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "out/paper")

def load(case, kind):
    out = {}
    for d in sorted((root / case).glob("seed*")):
        f = d / kind / "summary.json"
        if f.exists():
            out[int(d.name[4:])] = json.loads(f.read_text())["analysis"]
    return out

def fmt(v, nd=2):
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)

def row(name, values, nd=2):
    vals = [v for v in values.values() if v is not None]
    med = statistics.median(vals) if vals else None
    never = sum(1 for v in values.values() if v is None)
    per = " / ".join(fmt(values[s], nd) for s in sorted(values))
    note = f" ({never} never)" if never else ""
    return f"| {name} | {fmt(med, nd)}{note} | {per} |"

def stays_within(case, seed, name, limit):
    """Hours from which |estimate − truth| of `name` stays below `limit` (CSV units)."""
    import csv
    d = root / case / f"seed{seed}" / "calibration"
    try:
        with open(d / "truth.csv") as f:
            truth = {r["t_ns"]: float(r[name]) for r in csv.DictReader(f)}
        last_bad, t_last = 0.0, None
        with open(d / "estimate.csv") as f:
            for r in csv.DictReader(f):
                t = truth.get(r["t_ns"])
                if t is None:
                    continue
                ts = float(r["t_s"]) / 3600.0
                if not abs(float(r[name]) - t) < limit:
                    last_bad = ts
                t_last = ts
        return None if t_last is None or last_bad >= t_last else last_bad
    except (OSError, KeyError, ValueError):
        return None

for case in [c.name for c in sorted(root.iterdir()) if c.is_dir()]:
    cal, cor = load(case, "calibration"), load(case, "correction")
    print(f"\n### {case}\n")
    if cal:
        print(f"Calibration, {len(cal)} seeds (seeds {', '.join(map(str, sorted(cal)))}): median | per seed\n")
        print("| quantity | median | per seed |\n|---|---|---|")
        for q in ["delta1", "delta2", "delta3"]:
            print(row(f"{q} final error (′)", {s: a["estimates"][q]["final_error"] for s, a in cal.items()}, 3))
            print(row(f"{q} settled after (h)", {s: a["estimates"][q]["settled_after_h"] for s, a in cal.items()}, 1))
        for q in ["delta1", "delta2", "delta3"]:
            print(row(f"{q}: |error| < 1′ from (h)", {s: stays_within(case, s, q, 1.0 / 60.0 * 3.141592653589793 / 180.0) for s in cal}, 2))
        for q in ["k0", "k1N", "k2", "k3N", "k4", "k5N", "mu12", "mu23", "mu31", "nu12", "nu23", "nu31", "c_e", "c_n", "c_h"]:
            print(row(f"{q} final error (deg/h)", {s: a["estimates"][q]["final_error"] for s, a in cal.items()}, 4))
            print(row(f"{q} final σ (deg/h)", {s: a["estimates"][q]["final_sigma"] for s, a in cal.items()}, 4))
            print(row(f"{q} inside 3σ after 1 h", {s: a["estimates"][q]["within_3sigma_after_1h"] for s, a in cal.items()}, 3))
        print(row("min over states of 3σ containment after 1 h", {s: min(v["within_3sigma_after_1h"] for v in a["estimates"].values()) for s, a in cal.items()}, 3))
        print(row("mean NIS (calibration, 2 dof)", {s: a.get("mean_nis_calibration") for s, a in cal.items()}, 3))
    if cor:
        h = {s: a["heading"] for s, a in cor.items()}
        print(f"\nCorrection, {len(cor)} seeds: median | per seed\n")
        print("| quantity | median | per seed |\n|---|---|---|")
        for key, label, nd in [
            ("within_5arcmin_after_h", "10-min mean within 5′ after (h)", 2),
            ("within_2arcmin_after_h", "10-min mean within 2′ after (h)", 2),
            ("within_1arcmin_after_h", "10-min mean within 1′ after (h)", 2),
            ("rms_last_40h_arcmin", "per-sample RMS, last 40 h (′)", 3),
            ("rms_10min_mean_last_40h_arcmin", "10-min-mean RMS, last 40 h (′)", 3),
            ("max_abs_last_40pct_arcmin", "max |error|, last 40 % (′)", 2),
            ("within_3sigma_after_2h", "inside 3σ after 2 h", 4),
            ("mean_10min_final_arcmin", "10-min mean at the end (′)", 3),
        ]:
            print(row(label, {s: v.get(key) for s, v in h.items()}, nd))
        print(row("mean NIS (correction, 1 dof)", {s: a.get("mean_nis_correction") for s, a in cor.items()}, 3))
