#!/usr/bin/env bash
# The evidence table of issue 16 (docs/vertical.md §12): for each vertical `given`, `fog`, `mems`
# (the scenario's `[imu] grade`, `lever_arm_m = [0, 0, 5]` for the IMUs) × the paper correction
# from 100′, the paper calibration and the under-way correction with turns, seeds 1–5, one
# `ssgc experiment --in-process` run each (JOBS at a time, at most 2), then
# scripts/vertical-evidence.py writes OUT/table.md (the table beside the budget of §7),
# OUT/per-seed.md and OUT/metrics.json.
#
#   scripts/vertical-evidence.sh OUT                   # the cut of §12 (≈ 65 min on the shared VM at load 9–13)
#   CORRECTION_H=90 CALIBRATION_H=50 UNDERWAY_H=90 scripts/vertical-evidence.sh OUT   # full length
#   SEEDS="1 2" GRADES="given fog" CASES=correction scripts/vertical-evidence.sh OUT
#
# Idempotent: a run whose scenario and `ssgc`/`ssgc-lab` binaries are those of its stamp is not run
# again (a rebuilt binary runs everything again); the table is always rewritten from the runs present.
# The CSVs are kept gzipped (OUT/<case>/<grade>/seed<N>/{truth,estimate}.csv.gz).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 1 ] || { echo "usage: $0 OUT_DIR" >&2; exit 2; }
OUT=$1
SEEDS=${SEEDS:-"1 2 3 4 5"}
GRADES=${GRADES:-"given fog mems"}
CASES=${CASES:-"correction calibration underway"}
JOBS=${JOBS:-2}
CORRECTION_H=${CORRECTION_H:-30}
CALIBRATION_H=${CALIBRATION_H:-20}
UNDERWAY_H=${UNDERWAY_H:-40}
SSGC=${SSGC:-target/release/ssgc}
[ "$JOBS" -ge 1 ] && [ "$JOBS" -le 2 ] || { echo "JOBS must be 1 or 2" >&2; exit 2; }
[ -x "$SSGC" ] || cargo build --release -p ssgc-client -p ssgc-lab -p sensors-sim -p ssgc-service
mkdir -p "$OUT/scenarios"
OUT=$(realpath "$OUT")
SSGC=$(realpath "$SSGC")
# `ssgc experiment` runs the sibling `ssgc-lab` (simulator and service linked in): both are stamped.
BINARY=$(cat "$SSGC" "$(dirname "$SSGC")/ssgc-lab" | sha256sum | cut -c1-16)

source_of() { # case → scenario file, hours
  case "$1" in
    correction) echo "scenarios/paper-fig3-correction.toml $CORRECTION_H" ;;
    calibration) echo "scenarios/paper-fig3-calibration.toml $CALIBRATION_H" ;;
    underway) echo "scenarios/cases/underway-correction.toml $UNDERWAY_H" ;;
    *) echo "unknown case $1" >&2; exit 2 ;;
  esac
}

# One scenario per case and grade: the duration cut, and for an IMU its grade and lever arm.
for c in $CASES; do
  read -r src hours < <(source_of "$c")
  grep -q '^duration_h = ' "$src" && grep -q '^\[imu\]$' "$src" \
    || { echo "$src: no duration_h or [imu] line to override" >&2; exit 1; }
  for g in $GRADES; do
    case "$g" in
      given) imu='[imu]' ;;
      fog | mems) imu="[imu]\ngrade = \"$g\"\nlever_arm_m = [0.0, 0.0, 5.0]" ;;
      *) echo "unknown grade $g" >&2; exit 2 ;;
    esac
    # A turn at or after the cut is dropped (the scenario rejects a turn outside the run).
    sed -e "s/^duration_h = .*/duration_h = $hours/" -e "s/^\[imu\]$/$imu/" "$src" \
      | awk -v h="$hours" '
          /^\[\[motion\.turns\]\]$/ { held = $0 "\n"; holding = 1; next }
          holding && /^at_h = / { split($0, a, "= "); drop = (a[2] + 0 >= h) }
          holding && /^$/ { if (!drop) printf "%s", held; print; holding = 0; drop = 0; next }
          holding { held = held $0 "\n"; next }
          { print }' > "$OUT/scenarios/$c-$g.toml.new"
    mv "$OUT/scenarios/$c-$g.toml.new" "$OUT/scenarios/$c-$g.toml"
  done
done

one() { # case grade seed
  local dir="$OUT/$1/$2/seed$3" scenario="$OUT/scenarios/$1-$2.toml"
  local stamp; stamp="$BINARY $(sha256sum "$scenario" | cut -c1-16) seed $3"
  if [ -f "$dir/stamp" ] && [ "$(cat "$dir/stamp")" = "$stamp" ]; then
    echo "up to date: $1 $2 seed $3"
    return
  fi
  rm -rf "$dir"
  mkdir -p "$dir"
  local t0=$SECONDS
  if ! "$SSGC" experiment --in-process --scenario "$scenario" --out "$dir" --seed "$3" \
    > "$dir/experiment.log" 2>&1; then
    echo "FAILED: $1 $2 seed $3 (see $dir/experiment.log)" >&2
    return 1
  fi
  gzip -1 -f "$dir/truth.csv" "$dir/estimate.csv"
  echo "$stamp" > "$dir/stamp"
  python3 scripts/vertical-evidence.py --run "$dir"
  echo "done: $1 $2 seed $3 in $((SECONDS - t0)) s"
}
export -f one
export OUT SSGC BINARY

# Seed-major order: an interrupted run leaves every cell of the table with its first seeds.
for s in $SEEDS; do for c in $CASES; do for g in $GRADES; do echo "$c $g $s"; done; done; done \
  | xargs -r -P "$JOBS" -L 1 bash -c 'one $0 $1 $2'

date -u +%Y-%m-%dT%H:%MZ > "$OUT/finished"
python3 scripts/vertical-evidence.py "$OUT" --hours "correction=$CORRECTION_H" \
  --hours "calibration=$CALIBRATION_H" --hours "underway=$UNDERWAY_H"
