#!/usr/bin/env bash
# Reproduces the figures of docs/paper-reproduction.md (issue 3): for each case and seed, a 50 h
# calibration run, then a 90 h correction run from a 100′ heading error that starts from the
# calibration file the first run wrote. Runs in-process (`ssgc experiment --in-process`, which a
# test shows writes the same files as the two processes over the bus), JOBS at a time.
#
#   scripts/paper-experiments.sh                      # everything (≈ 30 min on 2 cores)
#   CASES=paper SEEDS="1 2" scripts/paper-experiments.sh
#
# Output: $OUT/<case>/seed<N>/{calibration,correction}/ with the CSVs, summary.json and plots;
# then scripts/summarize.py $OUT prints the tables of the doc.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/paper}
CASES=${CASES:-"paper lat30 lat75 underway"}
SEEDS=${SEEDS:-"1 2 3 4 5"}
JOBS=${JOBS:-2}
SSGC=${SSGC:-target/release/ssgc}
[ -x "$SSGC" ] || cargo build --release -p ssgc-client -p ssgc-lab -p sensors-sim -p ssgc-service

scenario() { # case kind → file
  case "$1" in
    paper) echo "scenarios/paper-fig3-$2.toml" ;;
    iterated) echo "scenarios/paper-fig3-$2.toml" ;;
    *) echo "scenarios/cases/$1-$2.toml" ;;
  esac
}

one() { # case seed
  local c=$1 s=$2 dir="$OUT/$1/seed$2"
  mkdir -p "$dir"
  local cal; cal=$(scenario "$c" calibration)
  local cor; cor=$(scenario "$c" correction)
  if [ "$c" != iterated ]; then
    "$SSGC" experiment --in-process --scenario "$cal" --out "$dir/calibration" --seed "$s" \
      > "$dir/calibration.log" 2>&1
  fi
  # The correction run starts from the calibration this seed's calibration run wrote.
  local src="$OUT/${c/iterated/paper}/seed$s/calibration/calibration.toml"
  local tmp="$dir/correction-scenario.toml"
  sed "s|^\[filter\]|[filter]\ncalibration_in = \"$(realpath "$src")\"|" "$cor" > "$tmp"
  if [ "$c" = iterated ]; then
    printf '\n[service]\nconfig = "%s"\n' "$(realpath scenarios/cases/iterated-update.service.toml)" >> "$tmp"
  fi
  "$SSGC" experiment --in-process --scenario "$tmp" --out "$dir/correction" --seed "$s" \
    > "$dir/correction.log" 2>&1
  echo "done $c seed $s"
}
export -f one scenario
export OUT SSGC

jobs=()
for c in $CASES; do for s in $SEEDS; do jobs+=("$c $s"); done; done
printf '%s\n' "${jobs[@]}" | xargs -P "$JOBS" -L 1 bash -c 'one $0 $1'
