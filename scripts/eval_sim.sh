#!/usr/bin/env bash
# Simulates the five default evaluation worlds (procedural 0-2, house_expo:0000, house_expo:1451) with
# four depth cameras at the given noise level (default large) and seed (default 0), maps each
# run with eval-log, and prints one line of figures per world. Two worlds at a time; the run
# folders go to a temporary directory and are removed.
# Usage: scripts/eval_sim.sh [NOISE] [SEED]
set -euo pipefail
cd "$(dirname "$0")/.."
noise=${1:-large}
seed=${2:-0}
cargo build --release -q
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export tmp noise seed
printf '%s\n' procedural:0 procedural:1 procedural:2 house_expo:0000 house_expo:1451 \
  | xargs -P 2 -I{} bash -c 'w="{}"; d="$tmp/$(basename "$w" | tr : _)";
      ./target/release/prism-topomap sim "$w" --out "$d" --noise "$noise" --seed "$seed" --quiet >/dev/null &&
      ./target/release/prism-topomap eval-log "$d" --json 2>/dev/null | sed "s|\"log\":\"[^\"]*\"|\"log\":\"$w\"|"; rm -rf "$d"' \
  | python3 -c '
import json, sys
rows = [json.loads(line) for line in sys.stdin if line.strip()]
keys = ["frames", "locations", "components", "false_edges", "localized_fraction", "revisit_reuse", "loop_closures", "update_ms_median", "localization_ms_median", "frames_per_second", "peak_rss_mb"]
for r in sorted(rows, key=lambda r: r["log"]):
    print(r["log"].split("/")[-1], " ".join(f"{k}={round(r[k], 3)}" for k in keys))
'
