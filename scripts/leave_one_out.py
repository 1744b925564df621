#!/usr/bin/env python3
"""Leave-one-building-out selection over `scripts/leave_one_out.sh`'s runs (stdin, one
{"setting", "run"} object per line). For each log, the setting is chosen on the other logs by
(runs meeting every mapping target, fewest false edges, highest least revisit_reuse), and the
held-out log is reported at that setting beside its best and the default's figures."""
import json
import sys
from collections import defaultdict

from log_summary import meets_targets, name


def score(runs):
    """Higher is better: targets met, then fewest false edges, then the least reuse."""
    if not runs or any(r.get("failed") for r in runs):
        return (-1, float("-inf"), float("-inf"))
    return (sum(meets_targets(r) for r in runs), -sum(r["false_edges"] for r in runs),
            min(r["revisit_reuse"] for r in runs))


def describe(runs):
    ok = [r for r in runs if not r.get("failed")]
    if not ok:
        return "failed | - | - | -"
    return (f"{sum(meets_targets(r) for r in ok)}/{len(runs)} | "
            f"{sum(r['false_edges'] for r in ok)} | "
            f"{min(r['revisit_reuse'] for r in ok):.3f} | "
            f"{min(r['localized_fraction'] for r in ok):.3f}")


def main():
    runs = defaultdict(list)  # (setting, log) -> runs
    for line in sys.stdin:
        if line.strip():
            row = json.loads(line)
            run = row["run"]
            runs[(row["setting"], name(run))].append(run)
    settings = sorted({s for s, _ in runs})
    logs = sorted({l for _, l in runs})
    print("| held-out log | chosen on the other five | targets met | false edges | least reuse "
          "| least localized | best setting for the log itself |")
    print("|---|---|---|---|---|---|---|")
    for held_out in logs:
        others = [l for l in logs if l != held_out]
        chosen = max(settings, key=lambda s: score([r for l in others for r in runs[(s, l)]]))
        own_best = max(settings, key=lambda s: score(runs[(s, held_out)]))
        print(f"| {held_out} | {chosen} | {describe(runs[(chosen, held_out)])} | {own_best} |")
    print()
    print("| setting | " + " | ".join(logs) + " |")
    print("|---|" + "---|" * len(logs))
    for s in settings:
        cells = []
        for l in logs:
            ok = [r for r in runs[(s, l)] if not r.get("failed")]
            cells.append(" ".join(f"{r['false_edges']}/{r['revisit_reuse']:.2f}" for r in ok) or "failed")
        print(f"| {s} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
