#!/bin/bash
# The haptic loop (TCP observer) alone and beside N stalled renderers, and
# the server's resident memory: the figures of BENCHMARKS.md, "Stalled
# renderers against the haptic loop". Loopback only, about a minute.
#   cargo build --release -p vesselsim-daemon -p vesselsim-clients --bins --examples
#   server/daemon/benches/stalled_renderers.sh [N=8] [PORT=7931]
set -eu
cd "$(dirname "$0")/../../.."
N=${1:-8}
PORT=${2:-7931}
OUT=$(mktemp -d)
target/release/vesseld serve --no-shm --listen 127.0.0.1:$PORT > "$OUT/server.out" 2> "$OUT/server.err" &
SPID=$!
trap 'kill -TERM $SPID 2>/dev/null || true' EXIT
sleep 3
rss() { awk '/VmRSS/{print $2}' /proc/$SPID/status; }
report() {
  python3 -c "
import json
r = json.load(open('$1'))
print('$2', 'samples/s %.0f' % (r['samples'] / r['duration_s']),
      'staleness p50 %.0f p99 %.0f us' % (r['staleness_us']['p50'], r['staleness_us']['p99']))"
}
for round in 1 2; do
  echo "round $round alone: rss $(rss) KiB"
  target/release/vessel-haptic --server tcp://127.0.0.1:$PORT --duration 10 --json > "$OUT/alone.json" 2>/dev/null
  report "$OUT/alone.json" "round $round alone:"
  target/release/examples/stalled_renderers tcp://127.0.0.1:$PORT "$N" 14 &
  LPID=$!
  sleep 2
  target/release/vessel-haptic --server tcp://127.0.0.1:$PORT --duration 10 --json > "$OUT/stalled.json" 2>/dev/null
  report "$OUT/stalled.json" "round $round beside $N stalled:"
  echo "round $round stalled: rss $(rss) KiB"
  wait $LPID
  sleep 2
  echo "round $round after: rss $(rss) KiB"
done
