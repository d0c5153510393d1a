#!/usr/bin/env bash
# Sensitivity of the steady-state heading accuracy in correction mode (docs/filter-tuning.md):
# variants of scenarios/paper-fig3-correction.toml in pickoff noise (5″, 15″, 45″), roll/pitch
# noise (10″, 30″, 90″), latitude (0°, 30°, 60°, 75°, 84.99°) and case modulation (on / off),
# one at a time from the paper's values (15″, 30″, 59.93°, 10 min), each a Monte Carlo of RUNS
# runs of HOURS h with the scenario's fixed a-priori errors (the paper's start: 100′ heading
# error, calibrated coefficients), seeds 1..RUNS. The filter is told the true noise levels (the
# service config follows the scenario). Writes OUT/table.md.
#
#   scripts/sensitivity.sh [RUNS=4] [HOURS=12] [OUT=out/sensitivity] [THREADS=2]
#   (SSGC_BIN=path: the ssgc binary to use, default target/release/ssgc)
#
# "Steady state" is the last 40 % of each run (RMS of the 1 Hz heading error over all runs).
# Modulation off is a period of 1e12 s (the case stands still over the run). 85° itself lies on
# the instrument's validity limit (|φ| > 85° is reported invalid) and the 10 m position noise
# crosses it every other sample, so the table uses 84.99°.
set -euo pipefail
RUNS=${1:-4}
HOURS=${2:-12}
OUT=${3:-out/sensitivity}
THREADS=${4:-2}
cd "$(dirname "$0")/.."
BASE=scenarios/paper-fig3-correction.toml
SSGC=${SSGC_BIN:-target/release/ssgc}
[ -x "$SSGC" ] || cargo build --release -p ssgc-client -p ssgc-lab
mkdir -p "$OUT/scenarios"

# name key value: a copy of the base with `key = value` replaced (the key must exist once).
variant() {
    local name=$1 key=$2 value=$3 file="$OUT/scenarios/$1.toml"
    if [ "$(grep -c "^$key = " "$BASE")" != 1 ]; then
        echo "sensitivity.sh: $key is not a single key of $BASE" >&2
        exit 1
    fi
    sed -E "s|^($key = )[^#]*(#.*)?$|\1$value \2|" "$BASE" >"$file"
    echo "$file"
}

VARIANTS=(
    "base pickoff_noise_arcsec 15"
    "pickoff-5 pickoff_noise_arcsec 5"
    "pickoff-45 pickoff_noise_arcsec 45"
    "rollpitch-10 roll_pitch_noise_arcsec 10"
    "rollpitch-90 roll_pitch_noise_arcsec 90"
    "lat-0 lat_deg 0"
    "lat-30 lat_deg 30"
    "lat-60 lat_deg 60"
    "lat-75 lat_deg 75"
    "lat-85 lat_deg 84.99"
    "modulation-off modulation_period_s 1e12"
)
for v in "${VARIANTS[@]}"; do
    set -- $v
    file=$(variant "$1" "$2" "$3")
    if [ -f "$OUT/$1/montecarlo.json" ]; then
        echo "== $1: kept $OUT/$1 (delete it to rerun)"
        continue
    fi
    echo "== $1 ($2 = $3): $RUNS runs of $HOURS h"
    nice -n 10 "$SSGC" montecarlo --scenario "$file" --runs "$RUNS" --duration-h "$HOURS" \
        --threads "$THREADS" --initial-errors scenario --out "$OUT/$1" 2>"$OUT/$1.log" | tail -n 4
done

python3 - "$OUT" "$RUNS" "$HOURS" <<'PY'
import json, sys
out, runs, hours = sys.argv[1], sys.argv[2], sys.argv[3]
rows = [
    ("pickoff noise", "5″", "pickoff-5"), ("pickoff noise", "15″ (paper)", "base"),
    ("pickoff noise", "45″", "pickoff-45"),
    ("roll/pitch noise", "10″", "rollpitch-10"), ("roll/pitch noise", "30″ (paper)", "base"),
    ("roll/pitch noise", "90″", "rollpitch-90"),
    ("latitude", "0°", "lat-0"), ("latitude", "30°", "lat-30"),
    ("latitude", "59.93° (paper)", "base"), ("latitude", "60°", "lat-60"),
    ("latitude", "75°", "lat-75"), ("latitude", "84.99°", "lat-85"),
    ("modulation", "on, 10 min (paper)", "base"), ("modulation", "off", "modulation-off"),
]
lines = [
    f"{runs} runs × {hours} h per row (seeds 1–{runs}, scenario a-priori errors); steady state = "
    "last 40 % of each run.",
    "",
    "| parameter | value | steady heading RMS, ′ | per-run steady RMS, ′ (min–max) | heading ±3σ containment | heading NEES/dof | gated |",
    "|---|---|---|---|---|---|---|",
]
for param, value, name in rows:
    try:
        doc = json.load(open(f"{out}/{name}/montecarlo.json"))
    except OSError:
        lines.append(f"| {param} | {value} | not run | | | | |")
        continue
    s = doc["summary"]
    per_run = []
    import csv
    with open(f"{out}/{name}/runs.csv") as f:
        per_run = [float(r["steady_heading_rms_arcmin"]) for r in csv.DictReader(f)]
    lines.append(
        f"| {param} | {value} | {s['steady_heading_rms_arcmin']:.3f} | "
        f"{min(per_run):.3f}–{max(per_run):.3f} | {100 * s['heading_inside_3sigma']:.2f} % | "
        f"{s['heading_nees']['mean_per_dof']:.2f} | {s['gated']} |"
    )
text = "\n".join(lines) + "\n"
open(f"{out}/table.md", "w").write(text)
print(text)
PY
