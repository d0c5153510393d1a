#!/usr/bin/env bash
# Soak: `ssgc up` in real time for SOAK_MIN minutes (default 120), with a client query every
# 10 s, sampling RSS and open file descriptors of ssgc-sim and ssgc-service every minute.
# Output: $OUT/samples.csv (minute, pid, process, rss_kib, fds) and $OUT/summary.txt.
#   scripts/soak.sh [OUT_DIR]        (default out/soak; BIN=dir to use prebuilt binaries)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/soak}
MIN=${SOAK_MIN:-120}
mkdir -p "$OUT"
if [ -z "${BIN:-}" ]; then cargo build --release -q; BIN=./target/release; fi
"$BIN/ssgc" up >"$OUT/up.log" 2>&1 &
UP=$!
trap 'kill -INT $UP 2>/dev/null || true' EXIT
sleep 5
echo "minute,process,pid,rss_kib,fds" >"$OUT/samples.csv"
: >"$OUT/queries.log"
fails=0
for m in $(seq 0 "$MIN"); do
  for name in ssgc-sim ssgc-service; do
    pid=$(pgrep -P "$UP" -x "$name" | head -1 || true)
    if [ -z "$pid" ]; then echo "$m,$name,dead,," >>"$OUT/samples.csv"; continue; fi
    rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status")
    fds=$(ls "/proc/$pid/fd" | wc -l)
    echo "$m,$name,$pid,$rss,$fds" >>"$OUT/samples.csv"
  done
  [ "$m" -eq "$MIN" ] && break
  for _ in 1 2 3 4 5 6; do
    "$BIN/ssgc" heading >>"$OUT/queries.log" 2>&1 || fails=$((fails + 1))
    sleep 10
  done
done
"$BIN/ssgc" status >"$OUT/status-final.txt" 2>&1 || true
kill -INT $UP; wait $UP || true
trap - EXIT
python3 - "$OUT" "$fails" <<'PY'
import csv, sys
out, fails = sys.argv[1], int(sys.argv[2])
rows = [r for r in csv.DictReader(open(f"{out}/samples.csv")) if r["pid"] != "dead"]
lines = []
for p in ("ssgc-sim", "ssgc-service"):
    rs = [r for r in rows if r["process"] == p]
    if not rs:
        lines.append(f"{p}: no samples"); continue
    rss = [int(r["rss_kib"]) for r in rs]; fds = [int(r["fds"]) for r in rs]
    after = rss[5:] or rss
    lines.append(f"{p}: {len(rs)} samples, pids {sorted(set(r['pid'] for r in rs))}, "
                 f"RSS first {rss[0]} KiB, min/max after 5 min {min(after)}/{max(after)} KiB, "
                 f"last {rss[-1]} KiB; fds first {fds[0]}, min/max {min(fds)}/{max(fds)}, last {fds[-1]}")
lines.append(f"client queries failed (exit != 0): {fails}")
open(f"{out}/summary.txt", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
PY
