#!/usr/bin/env bash
# Runs eval-log on both shared CARMEN logs at large noise for the given seeds (default 0-4),
# two runs at a time, and prints one line of figures per run plus the worst of each figure.
# Usage: scripts/eval_logs.sh [SEEDS...]
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=${*:-0 1 2 3 4}
cargo build --release -q
data=../shared/data/carmen
jobs=()
for seed in $seeds; do
  for log in intel-corrected.log.gz freiburg-079-corrected.log.gz; do
    jobs+=("$log $seed")
  done
done
printf '%s\n' "${jobs[@]}" | xargs -P 2 -L 1 bash -c './target/release/prism-topomap eval-log '"$data"'/$0 --noise large --seed $1 --json 2>/dev/null' \
  | python3 -c '
import json, sys
rows = [json.loads(line) for line in sys.stdin if line.strip()]
keys = ["components", "false_edges", "edges_over_6_deg", "worst_edge_heading_deg", "localized_fraction", "revisit_reuse", "locations", "update_ms_median", "localization_ms_median", "peak_rss_mb"]
for r in sorted(rows, key=lambda r: (r["log"], r["seed"])):
    print(r["log"].split("/")[-1].split("-corrected")[0], "seed", r["seed"], " ".join(f"{k}={round(r[k], 3)}" for k in keys))
worst = {k: (max if k in ("components", "false_edges", "edges_over_6_deg", "worst_edge_heading_deg", "update_ms_median", "localization_ms_median", "peak_rss_mb") else min)(r[k] for r in rows) for k in keys}
print("worst", " ".join(f"{k}={round(v, 3)}" for k, v in worst.items()))
'
