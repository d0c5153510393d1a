#!/usr/bin/env bash
# Load test of issue 4: a real-time pipeline (ssgc-sim --speed 1 on scenarios/default.toml +
# ssgc-service, started by `ssgc up`) for DURATION_S seconds (default 600) while
# `stress-ng --cpu 2` keeps both cores busy. Reports the deadline-miss fraction
# (deadline_misses / esg_processed from `ssgc status --json`), the service's cycle times, the
# end-to-end latency seen by an event-driven client (`ssgc-bench listen`) and the simulator's
# pacing lateness. stress-ng and the pipeline are stopped on any exit (trap).
#
#   bash bench/run-load.sh            # from the workspace, after `cargo build --release`
#   DURATION_S=60 STRATEGY=hybrid OUT=/tmp/load bash bench/run-load.sh
#   RT=1 bash bench/run-load.sh       # the pipeline and the listener under SCHED_FIFO 50 (chrt)
#   BIN=/path/to/binaries bash bench/run-load.sh   # default target/release
set -euo pipefail

cd "$(dirname "$0")/.."
DURATION_S=${DURATION_S:-600}
STRATEGY=${STRATEGY:-event}
RT=${RT:-0}
BIN=${BIN:-target/release}
PRIO=()
[[ $RT == 1 ]] && PRIO=(chrt -f 50)
OUT=${OUT:-/tmp/ssgc-load-$$}
mkdir -p "$OUT"

for b in ssgc ssgc-sim ssgc-service ssgc-bench; do
    [[ -x $BIN/$b ]] || { echo "run-load.sh: $BIN/$b not built (cargo build --release)" >&2; exit 2; }
done
if ! command -v stress-ng >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq stress-ng >/dev/null
fi

export SSGC_IOX2_PREFIX="ssgcload$$_"
# The scenario with the chosen wait strategy (default.toml has no [service] section).
SCENARIO=$OUT/default-$STRATEGY.toml
{ cat scenarios/default.toml; printf '\n[service]\nwait_strategy = "%s"\n' "$STRATEGY"; } >"$SCENARIO"

STRESS= UP= LISTEN=
cleanup() {
    [[ -n $LISTEN ]] && kill "$LISTEN" 2>/dev/null || true
    [[ -n $UP ]] && kill -INT "$UP" 2>/dev/null && wait "$UP" 2>/dev/null || true
    [[ -n $STRESS ]] && kill "$STRESS" 2>/dev/null && wait "$STRESS" 2>/dev/null || true
    # iceoryx2 leaves a management file per resource prefix; this prefix is never used again.
    rm -f /dev/shm/"$SSGC_IOX2_PREFIX"* 2>/dev/null || true
}
trap cleanup EXIT INT TERM

stress-ng --cpu 2 --timeout $((DURATION_S + 120))s --quiet &
STRESS=$!
sleep 2
echo "$(date -u +%FT%TZ) load: stress-ng --cpu 2 (pid $STRESS); ssgc up --speed 1, $STRATEGY, ${DURATION_S} s, RT=$RT"
"${PRIO[@]}" $BIN/ssgc up --scenario "$SCENARIO" --speed 1 >"$OUT/up.log" 2>&1 &
UP=$!
# Wait for the service to publish its first status, then listen for the whole run.
for _ in $(seq 100); do
    $BIN/ssgc status --json >/dev/null 2>&1 && break
    sleep 0.2
done
"${PRIO[@]}" $BIN/ssgc-bench listen --seconds "$DURATION_S" --json "$OUT/latency.json" >"$OUT/listen.txt" 2>"$OUT/listen.log" &
LISTEN=$!
START=$(date +%s)
wait "$LISTEN"
LISTEN=
$BIN/ssgc status --json >"$OUT/status.json"
cleanup
UP= STRESS=
ELAPSED=$(( $(date +%s) - START ))

python3 - "$OUT" "$ELAPSED" "$RT" <<'PY'
import json, sys
out, elapsed, rt = sys.argv[1], sys.argv[2], sys.argv[3]
s = json.load(open(f"{out}/status.json"))
lat = json.load(open(f"{out}/latency.json"))
c, cyc = s["counters"], s["cycle_time_us"]
n, miss = c["esg_processed"], c["deadline_misses"]
frac = miss / n if n else float("nan")
print(f"load test: {elapsed} s under stress-ng --cpu 2, RT={rt}")
print(f"  deadline misses: {miss} of {n} steps = {100 * frac:.4f} % (target < 0.01 %: {'met' if frac < 1e-4 else 'MISSED'})")
print(f"  ESG missed {c['esg_missed']}, ESG stale events {c['esg_stale_events']}, rejected {c['rejected_total']}")
print(f"  step µs: p50 {cyc['step']['p50']} p99 {cyc['step']['p99']} max {cyc['step']['max']}; "
      f"update µs: p50 {cyc['update']['p50']} p99 {cyc['update']['p99']} max {cyc['update']['max']}")
print(f"  end-to-end (event-driven client) µs: p50 {lat['p50_us']:.1f} p90 {lat['p90_us']:.1f} "
      f"p99 {lat['p99_us']:.1f} p99.9 {lat['p999_us']:.1f} max {lat['max_us']:.1f} "
      f"over {lat['samples']} samples ({lat['not_seen']} not seen)")
json.dump({"elapsed_s": int(elapsed), "rt": rt == "1", "deadline_miss_fraction": frac, "status": s, "latency": lat},
          open(f"{out}/load-summary.json", "w"), indent=2)
PY
grep -i -E "late|lateness" "$OUT/up.log" | tail -3 || true
echo "files in $OUT"
