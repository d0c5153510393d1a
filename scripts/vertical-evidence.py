#!/usr/bin/env python3
"""The evidence table of issue 16 from the runs of scripts/vertical-evidence.sh.

    scripts/vertical-evidence.py OUT [--hours case=H ...]

Reads OUT/<case>/<grade>/seed<N>/{truth,estimate}.csv[.gz], writes each run's figures to its
metrics.json (kept while the run's stamp is the same), then OUT/table.md (median, worst seed and
RMS over the seeds beside the budget of docs/vertical.md §7, with a verdict), OUT/per-seed.md
and OUT/metrics.json. Python 3 standard library only.

Per run, over the heading segment (the correction-mode rows, or the whole run without any):
tilt RMS of roll and pitch over its last 40 %; heading per-sample RMS and RMS of the 10-min
trailing mean over its last 40 %, first time the 10-min mean is within 5′ and 1′ (a full window
first), all over the rows not HEADING_DEGRADED; roll, pitch and heading inside ±3σ after the
segment's first 2 h (every row); mean NIS per dof after the first hour.
"""
import argparse
import csv
import gzip
import json
import math
import statistics
import sys
from pathlib import Path

VERSION = 2
ARCMIN = 180 * 60 / math.pi
ARCSEC = ARCMIN * 60
MODE_CALIBRATION, MODE_CORRECTION = 1, 2
WINDOW_S = 600.0
STEADY = 0.4
CASES = ["correction", "calibration", "underway"]
GRADES = ["given", "fog", "mems"]
CASE_TITLE = {
    "correction": "paper correction from 100′ (moored, 59.93° N)",
    "calibration": "paper calibration (moored, reference heading)",
    "underway": "under way, 10 kn, turns (correction from 100′)",
}

# docs/vertical.md §7 at 60°: tilt per axis (arcsec) and the heading error from the vertical
# through (V8)-(V9) (arcmin), each split into its constant-per-run part (accelerometer bias,
# misalignment, instability) and its fast part. The fast part without §7's aiding-noise term
# (29″ / 1.4″): the simulator's velocity over ground is exact. Given: white 30″, 0.86′.
BUDGET = {
    "given": {"tilt_const": 0.0, "tilt_fast": 30.0, "slow": 0.0, "fast": 0.86},
    "fog": {"tilt_const": 23.1, "tilt_fast": math.sqrt(2.9 ** 2 - 1.4 ** 2), "slow": 0.67,
            "fast": math.sqrt(0.08 ** 2 - 0.04 ** 2)},
    "mems": {"tilt_const": 461.0, "tilt_fast": math.sqrt(59.0 ** 2 - 29.0 ** 2), "slow": 13.3,
             "fast": math.sqrt(1.70 ** 2 - 0.85 ** 2)},
}
for _b in BUDGET.values():
    _b["tilt"] = math.hypot(_b["tilt_const"], _b["tilt_fast"])
# The paper scenario's pickoff noise (″) and reference heading noise (′), tan 59.93°.
PICKOFF_ARCSEC, REF_HEADING_ARCMIN, TAN_LAT = 15.0, 10.0, math.tan(math.radians(59.93))


def nis_budget(case, b):
    """Mean NIS per dof when the vertical channel's R takes the vertical's whole σ as white
    (docs/vertical.md §6, §9) while only its fast part is white: (p² + f²) / (p² + σ²); in
    calibration averaged with the reference heading's channel, whose predicted variance carries
    tan φ σ through the heading σ."""
    vert = (PICKOFF_ARCSEC ** 2 + b["tilt_fast"] ** 2) / (PICKOFF_ARCSEC ** 2 + b["tilt"] ** 2)
    if case != "calibration":
        return vert
    h = TAN_LAT * b["tilt"] / 60
    return (vert + REF_HEADING_ARCMIN ** 2 / (REF_HEADING_ARCMIN ** 2 + h ** 2)) / 2
GIVEN_WHITE_ARCMIN = 0.86
CONTAINMENT_REQUIRED = 0.99
TOLERANCE = 0.25
# χ² 5 % and 95 % quantiles, dof 1-10 (the spread of an RMS over that many random constants).
CHI2 = {1: (0.00393, 3.841), 2: (0.1026, 5.991), 3: (0.3518, 7.815), 4: (0.7107, 9.488),
        5: (1.1455, 11.070), 6: (1.6354, 12.592), 7: (2.1673, 14.067), 8: (2.7326, 15.507),
        9: (3.3251, 16.919), 10: (3.9403, 18.307)}


def chi2_band(k):
    """5 % and 95 % quantiles of χ²_k / k (Wilson-Hilferty beyond the table)."""
    if k in CHI2:
        lo, hi = CHI2[k]
        return lo / k, hi / k
    a = 2 / (9 * k)
    return tuple((1 - a + z * math.sqrt(a)) ** 3 for z in (-1.645, 1.645))


def wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


def read_columns(path, names):
    gz = path.with_name(path.name + ".gz")
    f = gzip.open(gz, "rt", newline="") if gz.exists() else open(path, newline="")
    with f:
        rows = csv.reader(f)
        header = next(rows)
        idx = [header.index(n) for n in names]
        cols = [[] for _ in names]
        for r in rows:
            for c, i in zip(cols, idx):
                c.append(float(r[i]))
    return cols


def rms(x):
    return math.sqrt(sum(v * v for v in x) / len(x)) if x else math.nan


def trailing_mean(t, x, window):
    out, start, s = [], 0, 0.0
    for i in range(len(t)):
        s += x[i]
        while t[start] <= t[i] - window:
            s -= x[start]
            start += 1
        out.append(s / (i - start + 1))
    return out


def inside(err, sig):
    n = len(err)
    k = sum(1 for e, s in zip(err, sig) if abs(e) <= 3 * s)
    return k, n


def run_metrics(d):
    tt, th, tr, tp, tlat = read_columns(
        d / "truth.csv", ["t_s", "heading_rad", "roll_rad", "pitch_rad", "lat_rad"])
    names = ["t_s", "mode", "heading_rad", "heading_sigma_rad", "nis", "degraded",
             "roll_rad", "pitch_rad", "sigma_roll_rad", "sigma_pitch_rad"]
    et, mode, eh, es, nis, deg, er, ep, sr, sp = read_columns(d / "estimate.csv", names)
    truth = {round(t * 1e6): i for i, t in enumerate(tt)}
    pairs = [(truth[round(t * 1e6)], j) for j, t in enumerate(et) if round(t * 1e6) in truth]
    has_h = [p for p in pairs if math.isfinite(eh[p[1]])]
    seg = [p for p in has_h if mode[p[1]] == MODE_CORRECTION]
    segment = "correction"
    if not seg:
        seg, segment = has_h, "whole run"
    start, end = et[seg[0][1]], et[seg[-1][1]]
    steady_from = start + (1 - STEADY) * (end - start)
    herr = {j: wrap(eh[j] - th[i]) * ARCMIN for i, j in seg}
    hsig = {j: es[j] * ARCMIN for i, j in seg}
    valid = [j for i, j in seg if deg[j] == 0]
    vt = [et[j] for j in valid]
    ve = [herr[j] for j in valid]
    mean = trailing_mean(vt, ve, WINDOW_S)
    tail = [k for k, t in enumerate(vt) if t >= steady_from]

    def first(limit):
        for k, t in enumerate(vt):
            if t - start >= WINDOW_S and abs(mean[k]) <= limit:
                return (t - start) / 3600
        return None

    after2 = [j for i, j in seg if et[j] >= start + 7200]
    m = {
        "segment": segment,
        "segment_h": [start / 3600, end / 3600],
        "heading_rms_arcmin": rms([ve[k] for k in tail]),
        "heading_mean10_rms_arcmin": rms([mean[k] for k in tail]),
        "heading_offset_arcmin": statistics.fmean(ve[k] for k in tail),
        "first_within_5_h": first(5.0),
        "first_within_1_h": first(1.0),
        "heading_inside": inside([herr[j] for j in after2], [hsig[j] for j in after2]),
        "degraded_share": 1 - len(valid) / len(seg),
    }
    for name, est, tru, sig in (("roll", er, tr, sr), ("pitch", ep, tp, sp)):
        rows = [(et[j], wrap(est[j] - tru[i]) * ARCSEC, sig[j] * ARCSEC) for i, j in pairs
                if math.isfinite(est[j]) and math.isfinite(sig[j])]
        tail_e = [e for t, e, s in rows if t >= steady_from]
        m[f"{name}_rms_arcsec"] = rms(tail_e)
        m[f"{name}_offset_arcsec"] = statistics.fmean(tail_e) if tail_e else math.nan
        later = [(e, s) for t, e, s in rows if t >= start + 7200]
        m[f"{name}_inside"] = inside([e for e, s in later], [s for e, s in later])
    # (V8)-(V9): the heading error the run's own tilt error gives, -tan φ ε_N with
    # ε_N = ε_roll cos K - ε_pitch sin K, averaged over the last 40 %.
    v8 = [-math.tan(tlat[i]) * (wrap(er[j] - tr[i]) * math.cos(th[i])
                                - wrap(ep[j] - tp[i]) * math.sin(th[i])) * ARCMIN
          for i, j in seg if et[j] >= steady_from and deg[j] == 0 and math.isfinite(er[j])]
    m["heading_offset_v8_arcmin"] = statistics.fmean(v8) if v8 else math.nan
    summary = json.loads((d / "summary.json").read_text())["analysis"]["estimates"]
    m["estimates_outside_3sigma"] = sorted(
        k for k, q in summary.items() if abs(q["final_error"]) > 3 * q["final_sigma"])
    want = MODE_CORRECTION if segment == "correction" else MODE_CALIBRATION
    dof = 1 if want == MODE_CORRECTION else 2
    v = [nis[j] for i, j in pairs if mode[j] == want and et[j] >= 3600 and math.isfinite(nis[j])]
    m["nis_per_dof"] = statistics.fmean(v) / dof if v else math.nan
    return m


def load_run(d):
    stamp = (d / "stamp").read_text().strip()
    cache = d / "metrics.json"
    if cache.exists():
        c = json.loads(cache.read_text())
        if c.get("stamp") == stamp and c.get("version") == VERSION:
            return c["metrics"]
    m = run_metrics(d)
    cache.write_text(json.dumps({"stamp": stamp, "version": VERSION, "metrics": m}, indent=1))
    return m


def fmt(x, digits=2):
    if x is None:
        return "never"
    if isinstance(x, float) and not math.isfinite(x):
        return "—"
    return f"{x:.{digits}f}"


def pct(k_n):
    k, n = k_n
    return 100.0 * k / n if n else math.nan


class Cell:
    """One grade's figure over the seeds, with its budget and verdict."""

    def __init__(self, text, verdict=""):
        self.text, self.verdict = text, verdict

    def md(self):
        return f"{self.text} {self.verdict}".strip()


def rms_cell(values, digits, budget=None, band=None, limit=None):
    """median / worst / RMS over seeds, the budget with the seeds' sampling band, the verdict."""
    med, worst, over = statistics.median(values), max(values), rms(values)
    text = f"**{fmt(over, digits)}** ({fmt(med, digits)} / {fmt(worst, digits)})"
    marks = []
    if budget is not None:
        text += f" · {fmt(budget, digits)}"
        if band:
            text += f" [{fmt(band[0], digits)}–{fmt(band[1], digits)}]"
        if abs(over / budget - 1) <= TOLERANCE:
            marks.append("✓")
        elif band and band[0] <= over <= band[1]:
            marks.append(f"~ ({over / budget - 1:+.0%}, inside the seeds' band)")
        else:
            marks.append(f"✗ ({over / budget - 1:+.0%})")
    if limit is not None:
        ok_all, ok_over = worst <= limit, over <= limit
        marks.append(f"≤ {limit}: " + ("✓" if ok_all else
                                        ("✓ over seeds, ✗ worst seed" if ok_over else "✗")))
    return Cell(text, " ".join(marks))


def band_of(fast, const, k):
    """RMS over k seeds of a constant-per-seed error of σ `const` plus white `fast`: 90 %."""
    lo, hi = chi2_band(k)
    return (math.sqrt(fast ** 2 + const ** 2 * lo), math.sqrt(fast ** 2 + const ** 2 * hi))


def v8_cell(runs, given):
    """The heading's constant error against -tan φ ε_N of the run's own tilt (V8)."""
    base = statistics.fmean(r["heading_offset_arcmin"] for r in given) if given else 0.0
    got = [r["heading_offset_arcmin"] - base for r in runs]
    want = [r["heading_offset_v8_arcmin"] for r in runs]
    resid = rms([a - b for a, b in zip(got, want)])
    text = (f"**{fmt(rms(got), 3)}** RMS, (V8) {fmt(rms(want), 3)}, residual {fmt(resid, 3)}"
            + (f" (given's {base:+.3f} removed)" if given else ""))
    if rms(want) < 1e-9:
        return Cell(text)
    return Cell(text, "✓" if resid <= TOLERANCE * rms(want) else f"✗ ({resid / rms(want):.0%})")


def estimates_cell(runs):
    counts = [len(r["estimates_outside_3sigma"]) for r in runs]
    names = sorted({n for r in runs for n in r["estimates_outside_3sigma"]})
    text = f"{statistics.median(counts):g} / {max(counts)}" + (f" ({', '.join(names)})" if names else "")
    return Cell(text, "✓" if max(counts) == 0 else "✗")


def time_cell(values, limit=None):
    never = sum(1 for v in values if v is None)
    got = sorted(v for v in values if v is not None)
    if not got:
        text = f"never ({never}/{len(values)})"
    else:
        med = statistics.median([math.inf if v is None else v for v in values])
        worst = "never" if never else fmt(got[-1])
        text = f"{fmt(med) if math.isfinite(med) else 'never'} / {worst}"
        if never:
            text += f" (never on {never}/{len(values)})"
    verdict = ""
    if limit is not None:
        verdict = f"≤ {limit} h: " + ("✓" if not never and got[-1] <= limit else "✗")
    return Cell(text, verdict)


def contain_cell(runs, key):
    k = sum(r[key][0] for r in runs)
    n = sum(r[key][1] for r in runs)
    per = [pct(r[key]) for r in runs]
    pooled = 100.0 * k / n if n else math.nan
    worst_i = min(range(len(per)), key=lambda i: per[i])
    text = f"**{pooled:.2f} %** ({statistics.median(per):.2f} / {per[worst_i]:.2f})"
    need = 100 * CONTAINMENT_REQUIRED
    if pooled >= need and per[worst_i] >= need:
        v = "✓"
    elif pooled >= need:
        v = f"✓ pooled, ✗ seed {runs[worst_i]['seed']}"
    else:
        v = "✗"
    return Cell(text, v)


def nis_cell(values, budget):
    """Median and the seed farthest from the budget; ✓ when every seed is within ±25 %."""
    med = statistics.median(values)
    worst = max(values, key=lambda v: abs(v / budget - 1))
    ok = all(abs(v / budget - 1) <= TOLERANCE for v in values)
    return Cell(f"**{med:.3f}** (worst {worst:.3f}) · {budget:.3f}",
                "✓" if ok else f"✗ ({med / budget - 1:+.0%})")


def case_rows(case, runs_by_grade):
    """The table's rows of one case: (figure, {grade: Cell})."""
    rows = []
    given = runs_by_grade.get("given")
    g_ps = rms([r["heading_rms_arcmin"] for r in given]) if given else None
    g_10 = rms([r["heading_mean10_rms_arcmin"] for r in given]) if given else None
    fig = {}

    def add(name, grade, cell):
        if name not in fig:
            fig[name] = {}
            rows.append((name, fig[name]))
        fig[name][grade] = cell

    for grade in GRADES:
        runs = runs_by_grade.get(grade)
        if not runs:
            continue
        b, k = BUDGET[grade], len(runs)
        for axis in ("roll", "pitch"):
            add(f"{axis} RMS, last 40 % (″)", grade,
                rms_cell([r[f"{axis}_rms_arcsec"] for r in runs], 1, b["tilt"],
                         band_of(b["tilt_fast"], b["tilt_const"], k) if b["tilt_const"] else None))
        req = case == "correction" and grade == "fog"
        # Per sample: the given run's figure with its white-vertical term replaced by the grade's
        # (docs/vertical.md §7); 10-min mean: the given run's with the grade's constant part.
        ps = [r["heading_rms_arcmin"] for r in runs]
        m10 = [r["heading_mean10_rms_arcmin"] for r in runs]
        # In calibration the reference heading observes the constant part: the estimates take
        # it (the row of the estimates below), the heading keeps the fast part only.
        slow = 0.0 if case == "calibration" else b["slow"]
        if g_ps is not None and grade != "given":
            base = math.sqrt(max(g_ps ** 2 - GIVEN_WHITE_ARCMIN ** 2, 0.0))
            fast = math.hypot(base, b["fast"])
            add("heading per-sample RMS, last 40 % (′)", grade,
                rms_cell(ps, 3, math.hypot(fast, slow), band_of(fast, slow, k) if slow else None,
                         1.5 if req else None))
            add("heading 10-min-mean RMS, last 40 % (′)", grade,
                rms_cell(m10, 3, math.hypot(g_10, slow) if slow else None,
                         band_of(g_10, slow, k) if slow else None, 1.0 if req else None))
        else:
            # §5: the white 30″ through (V8) and the pickoff noise, moored at 59.93°.
            add("heading per-sample RMS, last 40 % (′)", grade,
                rms_cell(ps, 3, 1.00 if case != "underway" else None))
            add("heading 10-min-mean RMS, last 40 % (′)", grade, rms_cell(m10, 3))
        if grade != "given":
            sd = [math.sqrt(max(r["heading_rms_arcmin"] ** 2 - r["heading_offset_arcmin"] ** 2, 0))
                  for r in runs]
            base = math.sqrt(max(g_ps ** 2 - GIVEN_WHITE_ARCMIN ** 2, 0.0)) if given else 0.0
            add("heading SD about the run's mean, last 40 % (′)", grade,
                rms_cell(sd, 3, math.hypot(base, b["fast"]) if given else None))
            add("heading mean error, last 40 %, against (V8) of the seed's tilt (′)", grade,
                v8_cell(runs, given))
        if case == "calibration":
            add("calibrated estimates beyond 3σ at the end (of 18)", grade, estimates_cell(runs))
        add("10-min mean first within 5′ (h)", grade,
            time_cell([r["first_within_5_h"] for r in runs], 2.0 if req else None))
        add("10-min mean first within 1′ (h)", grade,
            time_cell([r["first_within_1_h"] for r in runs]))
        for axis in ("roll", "pitch", "heading"):
            add(f"{axis} inside ±3σ after 2 h", grade, contain_cell(runs, f"{axis}_inside"))
        add("mean NIS per dof after 1 h", grade,
            nis_cell([r["nis_per_dof"] for r in runs], nis_budget(case, b)))
        if case == "underway":
            add("share HEADING_DEGRADED", grade,
                Cell(f"{statistics.median(r['degraded_share'] for r in runs):.4f}"))
    return rows


def per_seed(results):
    cols = [("roll ″", "roll_rms_arcsec", 1), ("pitch ″", "pitch_rms_arcsec", 1),
            ("roll mean ″", "roll_offset_arcsec", 1), ("pitch mean ″", "pitch_offset_arcsec", 1),
            ("hdg RMS ′", "heading_rms_arcmin", 3), ("hdg 10-min ′", "heading_mean10_rms_arcmin", 3),
            ("hdg mean ′", "heading_offset_arcmin", 3), ("5′ at h", "first_within_5_h", 2),
            ("1′ at h", "first_within_1_h", 2)]
    out = ["| case | grade | seed | " + " | ".join(c[0] for c in cols)
           + " | roll ±3σ | pitch ±3σ | hdg ±3σ | NIS/dof | degraded |",
           "|" + "---|" * (len(cols) + 8)]
    for case in CASES:
        for grade in GRADES:
            for r in results.get(case, {}).get(grade, []):
                out.append(f"| {case} | {grade} | {r['seed']} | "
                           + " | ".join(fmt(r[c[1]], c[2]) for c in cols)
                           + f" | {pct(r['roll_inside']):.2f} | {pct(r['pitch_inside']):.2f} | "
                           f"{pct(r['heading_inside']):.2f} | {r['nis_per_dof']:.3f} | "
                           f"{r['degraded_share']:.4f} |")
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--hours", action="append", default=[], help="case=H, for the caption")
    ap.add_argument("--run", action="store_true", help="OUT is one run: cache its metrics only")
    a = ap.parse_args()
    if a.run:
        load_run(a.out)
        return
    hours = dict(h.split("=", 1) for h in a.hours)
    results = {}
    for case in CASES:
        for grade in GRADES:
            d = a.out / case / grade
            for sd in sorted(d.glob("seed*"), key=lambda p: int(p.name[4:])):
                if not (sd / "stamp").exists():
                    continue
                try:
                    m = load_run(sd)
                except (OSError, ValueError, KeyError, IndexError, ZeroDivisionError) as e:
                    print(f"{sd}: cannot evaluate: {e}", file=sys.stderr)
                    continue
                m["seed"] = int(sd.name[4:])
                results.setdefault(case, {}).setdefault(grade, []).append(m)
    if not results:
        sys.exit(f"{a.out}: no finished run")
    lines = []
    seeds = sorted({r["seed"] for c in results.values() for g in c.values() for r in g})
    lines.append(f"Seeds {', '.join(map(str, seeds))}; "
                 + "; ".join(f"{c} {hours.get(c, '?')} h" for c in CASES if c in results)
                 + ". Cell: **RMS over the seeds** (median / worst seed) · budget "
                 "[90 % band of an RMS over this many seeds] verdict; containment: **pooled** "
                 "(median / worst seed); times: median / worst seed.\n")
    lines.append("| case | figure | given | fog | mems |")
    lines.append("|---|---|---|---|---|")
    for case in CASES:
        if case not in results:
            continue
        for name, cells in case_rows(case, results[case]):
            lines.append(f"| {CASE_TITLE[case]} | {name} | "
                         + " | ".join(cells[g].md() if g in cells else "" for g in GRADES) + " |")
    (a.out / "table.md").write_text("\n".join(lines) + "\n")
    (a.out / "per-seed.md").write_text(per_seed(results))
    (a.out / "metrics.json").write_text(json.dumps(results, indent=1))
    print((a.out / "table.md").read_text())


if __name__ == "__main__":
    main()
