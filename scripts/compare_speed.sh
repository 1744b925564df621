#!/usr/bin/env bash
# Times two builds of the binary against each other on every CARMEN log of a folder (default
# ../shared/data/carmen): `eval-log LOG --noise large --seed 0 --json`, one run at a time, the
# two builds in turn on each log, for ROUNDS rounds (default 3). Prints a markdown table of the
# medians over the rounds, "before → after", of the update, frame and localization times and
# the peak memory, and warns when the two builds' mapping figures differ.
# This machine's speed can drift by 2× within an hour, so a timing is only meaningful beside
# the other build's, run in the same rounds.
# Usage: scripts/compare_speed.sh [--data DIR] [--rounds N] BEFORE_BIN AFTER_BIN
set -euo pipefail
cd "$(dirname "$0")/.."
data=../shared/data/carmen
rounds=3
while [[ $# -gt 0 ]]; do
  case "$1" in
    --data) data=$2; shift 2 ;;
    --rounds) rounds=$2; shift 2 ;;
    -h|--help) sed -n 2,9p "$0"; exit 0 ;;
    *) break ;;
  esac
done
if [[ $# -ne 2 ]]; then
  sed -n 9p "$0" >&2
  exit 2
fi
before=$1
after=$2
logs=$(find "$data" -maxdepth 1 \( -name '*.log' -o -name '*.log.gz' -o -name '*.clf' -o -name '*.clf.gz' \) | sort)
if [[ -z "$logs" ]]; then
  echo "no CARMEN logs in $data" >&2
  exit 1
fi
for round in $(seq "$rounds"); do
  for log in $logs; do
    for build in before after; do
      bin=$before
      [[ $build == after ]] && bin=$after
      echo "round $round: $(basename "$log") ($build)" >&2
      "$bin" eval-log "$log" --noise large --seed 0 --json 2>/dev/null \
        | python3 -c 'import json, sys; d = json.load(sys.stdin); d["build"] = sys.argv[1]; print(json.dumps(d))' "$build" \
        || echo "{\"log\": \"$log\", \"build\": \"$build\", \"failed\": true}"
    done
  done
done | python3 -c '
import collections, json, statistics, sys

timings = ["update_ms_median", "update_ms_p99", "frame_ms_median", "frame_ms_p99",
           "localization_ms_median", "localization_latency_ms_median", "peak_rss_mb"]
mapping = ["false_edges", "revisit_reuse", "localized_fraction", "locations"]
runs = collections.defaultdict(list)
for line in sys.stdin:
    run = json.loads(line)
    runs[(run["log"], run["build"])].append(run)
logs = sorted({log for log, _ in runs})
print("| log | " + " | ".join(timings) + " |")
print("|---" * (len(timings) + 1) + "|")
for log in logs:
    before, after = runs.get((log, "before"), []), runs.get((log, "after"), [])
    name = log.rsplit("/", 1)[-1].split("-corrected")[0]
    if any(r.get("failed") for r in before + after) or not before or not after:
        print(f"| {name} | failed |")
        continue
    median = lambda rs, key: statistics.median(r[key] for r in rs)
    cells = [f"{median(before, k):.2f} → {median(after, k):.2f}" for k in timings]
    print(f"| {name} | " + " | ".join(cells) + " |")
    if any(before[0].get(k) != after[0].get(k) for k in mapping):
        print(f"warning: {name}: the builds map differently", file=sys.stderr)
'
