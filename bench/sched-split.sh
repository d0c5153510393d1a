#!/bin/bash
# usage: bench/sched-split.sh BINDIR LABEL SCENARIO [--in-process]
# Runs BINDIR/ssgc experiment and samples, every 0.1 s, /proc/PID/task/*/schedstat (on-CPU
# time, time runnable on a run queue, time slices) and voluntary/involuntary context
# switches of its ssgc-sim and ssgc-service (found by an environment tag): asleep = life -
# on CPU - waiting. Load-independent evidence of which side idles (BENCHMARKS.md, 2026-12-18).
# Writes /tmp/bf2/out-LABEL, /tmp/bf2/log-LABEL, /tmp/bf2/time-LABEL.
mkdir -p /tmp/bf2
BIN=$1; LABEL=$2; SC=$3; shift 3
OUT=/tmp/bf2/out-$LABEL; rm -rf $OUT
l0=$(cut -d' ' -f1 /proc/loadavg)
BF2TAG=$LABEL.$$ /usr/bin/time -f "%e wall %U user %S sys" -o /tmp/bf2/time-$LABEL $BIN/ssgc experiment --scenario $SC --out $OUT "$@" >/tmp/bf2/log-$LABEL 2>&1 &
EXP=$!
declare -A first last
while kill -0 $EXP 2>/dev/null; do
  now=$(date +%s.%N)
  for name in ssgc-sim ssgc-service; do
    for pid in $(pgrep -x $name); do
      grep -qa "BF2TAG=$LABEL.$$" /proc/$pid/environ 2>/dev/null || continue
      tot=$(cat /proc/$pid/task/*/schedstat 2>/dev/null | awk '{c+=$1; w+=$2; n+=$3} END {print c, w, n}')
      vol=$(cat /proc/$pid/task/*/status 2>/dev/null | awk '/^voluntary_ctxt/ {v+=$2} /^nonvoluntary_ctxt/ {nv+=$2} END {print v+0, nv+0}')
      [ -n "$tot" ] && [ "${tot%% *}" != 0 ] || continue
      [ -n "${first[$name]}" ] || first[$name]="$now"
      last[$name]="$now $tot $vol"
    done
  done
  sleep 0.1
done
wait $EXP
echo "== $LABEL $(cat /tmp/bf2/time-$LABEL) load $l0 -> $(cut -d' ' -f1 /proc/loadavg) run $(grep -o '"wall_time_s":[^,]*' $OUT/summary.json 2>/dev/null | cut -d: -f2)"
for name in ssgc-sim ssgc-service; do
  [ -n "${last[$name]}" ] || continue
  read t c w n v nv <<<"${last[$name]}"
  awk -v s=${first[$name]} -v t=$t -v c=$c -v w=$w -v n=$n -v v=$v -v nv=$nv -v name=$name 'BEGIN{life=t-s; printf "  %-13s life %6.2f s  cpu %6.2f s  runq %6.2f s  sleep %6.2f s  sleeps %7d  preempt %6d  cpu/life %.2f\n", name, life, c/1e9, w/1e9, life-c/1e9-w/1e9, v, nv, c/1e9/life}'
done
