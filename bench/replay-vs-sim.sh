#!/usr/bin/env bash
# Replay at --speed max against the simulator's lockstep on the same scenario (issue 15):
# N pairs, alternating which runs first, each into a fresh ssgc-service over the bus; prints
# both walls, their ratio and whether the estimates are byte-identical.
#   bench/replay-vs-sim.sh SCENARIO.toml RECORDING.mcap [PAIRS] [WORKDIR]
# RECORDING: `ssgc experiment --scenario SCENARIO.toml --out D --record` (D/run.mcap).
set -euo pipefail
scenario=$1 recording=$2 pairs=${3:-6} work=${4:-$(mktemp -d)}
export SSGC_IOX2_PREFIX=${SSGC_IOX2_PREFIX:-replayvs$$}
wall() { grep -o "in [0-9.]* s, speed-up" "$1" | tail -1 | awk '{print $2}'; }
sim() { rm -rf "$work/sim" && ssgc experiment --scenario "$scenario" --out "$work/sim" >/dev/null 2>&1; }
rep() { rm -rf "$work/rep" && ssgc experiment --replay "$recording" --out "$work/rep" >/dev/null 2>&1; }
echo "pair load simulator_s replay_s replay/simulator estimate.csv"
for i in $(seq 1 "$pairs"); do
    load=$(cut -d' ' -f1 /proc/loadavg)
    if (( i % 2 )); then sim; rep; else rep; sim; fi
    s=$(wall "$work/sim/sim.log") r=$(wall "$work/rep/replay.log")
    same=$(cmp -s "$work/sim/estimate.csv" "$work/rep/estimate.csv" && echo identical || echo DIFFERS)
    echo "$i $load $s $r $(awk -v s="$s" -v r="$r" 'BEGIN{printf "%.2f", r/s}') $same"
done
