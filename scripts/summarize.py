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
    if not values:
        return f"| {name} | — | |"
    vals = [v for v in values.values() if v is not None]
    med = statistics.median(vals) if vals else None
    never = sum(1 for v in values.values() if v is None)
    per = " / ".join(fmt(values[s], nd) for s in sorted(values))
    note = f" ({never} never)" if never else ""
    return f"| {name} | {fmt(med, nd)}{note} | {per} |"

def prior_sigmas(case, seed):
    """σ of the a-priori calibration file of a calibration run (misalignment in arcmin)."""
    import tomllib
    f = root / case / f"seed{seed}" / "calibration" / "calibration-in.toml"
    try:
        d = tomllib.loads(f.read_text())
    except OSError:
        return {}
    out = dict(d["coefficient_sigmas_deg_h"])
    for i, v in enumerate(d["misalignment_sigma_rad"]):
        out[f"delta{i + 1}"] = v * 180 / 3.141592653589793 * 60
    for n, v in zip(["c_e", "c_n", "c_h"], d["c_enh_sigma_deg_h"]):
        out[n] = v
    return out

def correlations(case, seeds):
    for s in seeds:
        f = root / case / f"seed{s}" / "calibration" / "final_covariance.json"
        if f.exists():
            d = json.loads(f.read_text())
            n, c = d["states"], d["correlation"]
            pairs = sorted(((abs(c[i][j]), n[i], n[j], c[i][j]) for i in range(len(n)) for j in range(i + 1, len(n))), reverse=True)
            return s, ", ".join(f"{a}–{b} {v:+.3f}" for _, a, b, v in pairs[:8])
    return None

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
        seeds = sorted(cal)
        print(f"Calibration, 50 h, seeds {', '.join(map(str, seeds))}: medians over the seeds, [min, max] of the final error.\n")
        prior = prior_sigmas(case, seeds[0])
        print("| state | prior σ | final σ | final σ / prior σ | final error | inside 3σ after 1 h (worst seed) |")
        print("|---|---|---|---|---|---|")
        for q in ["k0", "k1N", "k2", "k3N", "k4", "k5N", "mu12", "mu23", "mu31", "nu12", "nu23", "nu31",
                  "delta1", "delta2", "delta3", "c_e", "c_n", "c_h"]:
            e = [cal[s]["estimates"][q]["final_error"] for s in seeds]
            sg = [cal[s]["estimates"][q]["final_sigma"] for s in seeds]
            c = [cal[s]["estimates"][q]["within_3sigma_after_1h"] for s in seeds]
            unit = cal[seeds[0]]["estimates"][q]["unit"]
            ps = prior.get(q)
            ratio = statistics.median(sg) / ps if ps else None
            print(f"| {q} ({unit}) | {fmt(ps, 4)} | {statistics.median(sg):.4f} | {fmt(ratio, 3)} | "
                  f"{statistics.median(e):+.4f} [{min(e):+.4f}, {max(e):+.4f}] | {min(c):.3f} |")
        print("\n| quantity | median | per seed |\n|---|---|---|")
        for q in ["delta1", "delta2", "delta3"]:
            print(row(f"{q}: |error| < 1′ from (h)", {s: stays_within(case, s, q, 1.0 / 60.0 * 3.141592653589793 / 180.0) for s in cal}, 2))
        print(row("mean NIS after 1 h (2 dof)", {s: cal[s].get("mean_nis_calibration") for s in seeds}, 3))
        corr = correlations(case, seeds)
        if corr:
            print("\nLargest final correlations (seed %d): %s" % corr)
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
        print(row("10-min mean first within 5′ (h)", {s: v.get("first_within_5arcmin_h") for s, v in h.items()}, 2))
        print(row("10-min mean first within 1′ (h)", {s: v.get("first_within_1arcmin_h") for s, v in h.items()}, 2))
        print(row("mean NIS (correction, 1 dof)", {s: a.get("mean_nis_correction") for s, a in cor.items()}, 3))
        if any(a.get("heading_degraded_share", 0) > 0 for a in cor.values()):
            print(row("share of time HEADING_DEGRADED", {s: a.get("heading_degraded_share") for s, a in cor.items()}, 4))
            v = {s: a.get("heading_valid_only") or {} for s, a in cor.items()}
            for key, label, nd in [
                ("rms_last_40h_arcmin", "VALID rows: per-sample RMS, last 40 h (′)", 3),
                ("rms_10min_mean_last_40h_arcmin", "VALID rows: 10-min-mean RMS, last 40 h (′)", 3),
                ("max_abs_last_40pct_arcmin", "VALID rows: max |error|, last 40 % (′)", 2),
                ("within_3sigma_after_2h", "VALID rows: inside 3σ after 2 h", 4),
            ]:
                print(row(label, {s: x.get(key) for s, x in v.items()}, nd))
