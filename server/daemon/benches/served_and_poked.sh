#!/bin/bash
# The served default scene under a poking master: the share of 1 kHz ticks
# the loop skipped over DURATION seconds (BENCHMARKS.md, "Served and poked").
# The loop on CPU 0, the master on CPU 1 repeating the scripted poke (the
# wall touched for part of each 2 s cycle). Loopback only.
#   cargo build --release -p vesselsim-daemon -p vesselsim-clients --bins
#   server/daemon/benches/served_and_poked.sh [DURATION=60] [PORT=7932]
# BIN=DIR takes the binaries from DIR (another build, for before and after).
set -eu
cd "$(dirname "$0")/../../.."
DURATION=${1:-60}
PORT=${2:-7932}
BIN=${BIN:-target/release}
OUT=$(mktemp -d)
"$BIN"/vesseld serve ${CONFIG:+--config "$CONFIG"} --no-shm --loop-cpu 0 --listen 127.0.0.1:$PORT \
  > "$OUT/server.out" 2> "$OUT/server.err" &
SPID=$!
trap 'kill -TERM $SPID 2>/dev/null || true' EXIT
sleep 3
taskset -c 1 "$BIN"/vessel-console --server tcp://127.0.0.1:$PORT \
  --script poke --loop --duration "$DURATION" > "$OUT/console.out" 2> "$OUT/console.err"
sleep 1.5
kill -TERM $SPID
wait $SPID || true
cp "$OUT/server.err" /tmp/served_last.err
python3 - "$OUT/server.err" "$DURATION" <<'PY'
import re, sys
lines = [l for l in open(sys.argv[1]) if "step statistics" in l]
def field(l, k):
    m = re.search(k + r"=([0-9.]+)", l)
    return float(m.group(1)) if m else None
rows = [(field(l, "tick"), field(l, "overruns"), field(l, "p50_us"), field(l, "p99_us"),
         field(l, "max_us"), field(l, "cg")) for l in lines]
rows = [r for r in rows if r[0] is not None]
# The window: from the first statistics line after the master connected
# (the console's run) to the last; overruns are cumulative.
(t0, o0, *_), (t1, o1, *_) = rows[1], rows[-1]
ticks, skipped = t1 - t0, o1 - o0
print(f"ticks {ticks:.0f}, skipped {skipped:.0f} ({100 * skipped / max(ticks, 1):.2f} %)")
p50 = sorted(r[2] for r in rows[1:]); p99 = sorted(r[3] for r in rows[1:]); mx = sorted(r[4] for r in rows[1:])
cg = [r[5] for r in rows[1:] if r[5] is not None]
print(f"per-second step p50 {p50[0]:.0f}-{p50[-1]:.0f} us, p99 {p99[0]:.0f}-{p99[-1]:.0f} us, "
      f"max {mx[0]:.0f}-{mx[-1]:.0f} us, CG mean {min(cg):.2f}-{max(cg):.2f}")
PY
