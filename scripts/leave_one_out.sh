#!/usr/bin/env bash
# Leave one building out: runs `eval-log` (large noise) on every CARMEN log of a folder for each
# setting of a grid of configuration values, then, for each log in turn, picks the setting that
# does best on the other logs and reports the held-out log at that setting
# (scripts/leave_one_out.py). The grid is KEY=V1,V2,... for `[topomap]` keys; several KEY
# arguments make a product grid.
# PRISM_BIN=PATH runs another build of the binary; OUT=DIR keeps the runs (default a temp dir).
# Usage: scripts/leave_one_out.sh [--data DIR] [--jobs N] [--seeds "0 1"] KEY=V1,V2 [KEY=...]
set -euo pipefail
cd "$(dirname "$0")/.."
data=../shared/data/carmen
jobs=2
seeds=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --data) data=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    -h|--help) sed -n 2,9p "$0"; exit 0 ;;
    *) break ;;
  esac
done
[[ $# -gt 0 ]] || { echo "give at least one KEY=V1,V2,... (a [topomap] key)" >&2; exit 1; }
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
logs=$(find "$data" -maxdepth 1 \( -name '*.log' -o -name '*.log.gz' -o -name '*.clf' -o -name '*.clf.gz' \) | sort)
[[ -n "$logs" ]] || { echo "no CARMEN logs in $data" >&2; exit 1; }
[[ -n "${PRISM_BIN:-}" ]] || cargo build --release -q
bin=${PRISM_BIN:-./target/release/prism-topomap}
# The product grid, one setting per line as "key=value key=value".
settings=("")
for axis in "$@"; do
  key=${axis%%=*}
  IFS=, read -r -a values <<< "${axis#*=}"
  next=()
  for setting in "${settings[@]}"; do
    for value in "${values[@]}"; do
      next+=("${setting:+$setting }$key=$value")
    done
  done
  settings=("${next[@]}")
done
for setting in "${settings[@]}"; do
  file="$out/$(echo "$setting" | tr ' =' '_-').toml"
  { echo "[topomap]"; for pair in $setting; do echo "${pair%%=*} = ${pair#*=}"; done; } > "$file"
  for seed in $seeds; do
    for log in $logs; do
      echo "$file $log $seed"
    done
  done
done | xargs -P "$jobs" -L 1 bash -c '
  line=$("'"$bin"'" eval-log "$1" --noise large --seed "$2" --config "$0" --json 2>/dev/null) \
    || line="{\"log\": \"$1\", \"seed\": $2, \"failed\": true}"
  echo "{\"setting\": \"$(basename "$0" .toml)\", \"run\": $line}"' > "$out/runs.jsonl"
python3 scripts/leave_one_out.py < "$out/runs.jsonl"
