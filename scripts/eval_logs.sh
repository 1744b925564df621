#!/usr/bin/env bash
# Runs `eval-log` at large noise on every CARMEN log of a folder (default ../shared/data/carmen)
# for the given seeds (default 0-4), two runs at a time, and prints one row per run and a
# summary line (scripts/log_summary.py) with the worst value of each figure and the runs that
# meet the core mapper issue's targets.
# With --diagnose it adds, per log, why the revisit frames that were not reused were not (the
# categories of `eval-log --diagnose`) and the stage of each false edge.
# PRISM_BIN=PATH runs another build of the binary.
# Usage: scripts/eval_logs.sh [--data DIR] [--jobs N] [--config FILE] [--diagnose] [SEEDS...]
set -euo pipefail
cd "$(dirname "$0")/.."
data=../shared/data/carmen
jobs=2
config=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --data) data=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --config) config+=(--config "$2"); shift 2 ;;
    --diagnose) config+=(--diagnose); shift ;;
    -h|--help) sed -n 2,9p "$0"; exit 0 ;;
    *) break ;;
  esac
done
seeds=${*:-0 1 2 3 4}
logs=$(find "$data" -maxdepth 1 \( -name '*.log' -o -name '*.log.gz' -o -name '*.clf' -o -name '*.clf.gz' \) | sort)
if [[ -z "$logs" ]]; then
  echo "no CARMEN logs in $data" >&2
  exit 1
fi
[[ -n "${PRISM_BIN:-}" ]] || cargo build --release -q
for seed in $seeds; do
  for log in $logs; do
    echo "$log $seed"
  done
done | xargs -P "$jobs" -L 1 bash -c '"${PRISM_BIN:-./target/release/prism-topomap}" eval-log "$0" --noise large --seed "$1" --json '"${config[*]:-}"' 2>/dev/null || echo "{\"log\": \"$0\", \"seed\": $1, \"failed\": true}"' \
  | python3 scripts/log_summary.py
