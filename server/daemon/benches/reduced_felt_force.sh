#!/bin/bash
# The felt force over the probe trace, full models against reduced ones
# (BENCHMARKS.md, "Reduced model"): each variant scene is the shipped
# reduced tool scene with its meshes or model changed by the sed lines
# below, run with `vesseld run --trace ... --json`. Prints one line per
# scene: nodes, steps/s, mean and peak felt force. The reduced variants
# build their models on first use (seconds; the P2 one ~3 min) and are
# cached. The full P2 run takes ~3 min (12 steps/s).
#   cargo build --release -p vesselsim-daemon
#   server/daemon/benches/reduced_felt_force.sh
set -eu
cd "$(dirname "$0")/../../.."
BIN=${BIN:-target/release}
OUT=$(mktemp -d)
SCENES=config/scenes
REDUCED=$SCENES/tet_reduced_p2_468_tool.toml
TRACE=config/traces/catheter_probe_468.csv
MESHES="$(pwd)/config/meshes"
# Coarse 18×12×1 and fine 36×24×2 generator lines of the shipped scene.
COARSE='around = 18, along = 12, through = 1 }'
FINE='around = 36, along = 24, through = 2'
variant() { sed "s|\"../meshes|\"$MESHES|; $1" "$REDUCED" > "$OUT/$2.toml"; }
# Reduced from P1 2 700 nodes, shown on 468 and on its own mesh (no
# visual: it maps onto the 468-node tube).
variant "s/$FINE, order = 2 }/$FINE, order = 1 }/" reduced_p1_on_468
# Shown on 468, touching the 468-node mesh's own facets instead of the
# shipped scene's smooth collision lumen.
variant "s/$FINE, order = 2 }/$FINE, order = 1 }/; /^collision_mesh/d" reduced_p1_on_468_facets
variant "/^collision_mesh/d" reduced_p2_on_468_facets
variant "s/$FINE, order = 2 }/$FINE, order = 1 }/; s/$COARSE/$FINE }/; /^\[visual\]/d; /tube_lumen_visual/d" reduced_p1_on_2700
# The full models: the shipped scene without [reduced], on each mesh.
full() { variant "/^\[reduced\]/,\$d; s/$COARSE/$1/; /^\[visual\]/d; /tube_lumen_visual/d; s/^\[solver\]/[solver]\nlinear = \"cholesky\"/" "$2"; }
# (The full models touch their own surfaces: the shipped scene's smooth
# collision lumen goes with its [visual] lines above.)
full "$COARSE" full_p1_468
full "$FINE }" full_p1_2700
full "$FINE, order = 2 }" full_p2_17640
for s in "$OUT/full_p1_468.toml" "$OUT/full_p1_2700.toml" "$OUT/reduced_p1_on_2700.toml" \
         "$OUT/reduced_p1_on_468.toml" "$OUT/reduced_p1_on_468_facets.toml" "$OUT/full_p2_17640.toml" \
         "$OUT/reduced_p2_on_468_facets.toml" "$REDUCED"; do
  "$BIN"/vesseld run --scene "$s" --trace "$TRACE" --json 2>/dev/null | python3 -c "
import json, sys
r = json.load(sys.stdin); c = r['contact']
print(f\"{sys.argv[1]}: {r['nodes']} nodes, {r['steps_per_s']:.0f} steps/s, mean {1e3*c['mean_force_n']:.2f} mN, peak {1e3*c['max_force_n']:.2f} mN\")
" "$(basename "$s" .toml)"
done
