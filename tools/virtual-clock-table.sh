#!/usr/bin/env bash
# The virtual-clock table of docs/realtime.md, with each run's end-state
# hash: the shipped scenes cut by their trajectories on the virtual clock.
# A restructuring must print the same table before and after (the hashes
# are per kernel: see tests/golden_state_hash.rs).
#
#   tools/virtual-clock-table.sh [GRM]     (default: a release build)
set -euo pipefail
cd "$(dirname "$0")/.."
grm=${1:-}
if [ -z "$grm" ]; then
  cargo build --release --quiet --bin grm
  grm=${CARGO_TARGET_DIR:-target}/release/grm
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
row() { # name scene trajectory ticks
  "$grm" run "$2" --trajectory "configs/trajectories/$3.ron" --clock virtual \
    --ticks "$4" --report "$out/$1.json" >/dev/null 2>&1
  python3 - "$out/$1.json" "$1" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print(f"| {sys.argv[2]} | {r['ticks']} | {r['deadline_misses']} | {r['separations']} | "
      f"{r['splits']} | {r['reconstruction_ops']} | {r['elements_start']} → {r['elements_end']} | "
      f"{r['state_hash']} |")
PY
}
echo "| run | ticks | misses | faces | splits | operations | elements | state hash |"
echo "|---|---|---|---|---|---|---|---|"
row cube-32 configs/scenes/cube-32.ron cut-cube-32 1500
row cube-64 configs/scenes/cube-64.ron cut-cube-64 3000
row sphere-64 configs/scenes/sphere-64.ron cut-sphere-64 10000
row demo configs/scenes/block.ron demo-block 2400
row strip configs/scenes/strip.ron pull-strip 2500
