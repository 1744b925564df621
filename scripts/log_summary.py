#!/usr/bin/env python3
"""Summarises `eval-log --json` lines (stdin) as a Markdown table, one row per run, and a line
with the worst value of each figure and how many runs meet the core mapper issue's targets
(components 1, false_edges 0, localized_fraction >= 0.95, revisit_reuse >= 0.80 indoors and
>= 0.60 on freiburg-campus)."""
import json
import sys

KEYS = ["components", "false_edges", "edges_over_6_deg", "worst_edge_heading_deg",
        "localized_fraction", "revisit_reuse", "locations", "update_ms_median",
        "localization_ms_median", "peak_rss_mb", "edge_nees_median",
        "edges_within_chi_square_99"]
HIGHEST_IS_WORST = {"components", "false_edges", "edges_over_6_deg", "worst_edge_heading_deg",
                    "update_ms_median", "localization_ms_median", "peak_rss_mb", "locations",
                    "edge_nees_median"}


def name(row):
    return row["log"].split("/")[-1].split(".")[0].replace("-corrected", "")


def meets_targets(row):
    reuse = 0.6 if "campus" in name(row) else 0.8
    return (row["components"] == 1 and row["false_edges"] == 0
            and row["localized_fraction"] >= 0.95 and row["revisit_reuse"] >= reuse)


def main():
    rows = [json.loads(line) for line in sys.stdin if line.strip()]
    failed = [r for r in rows if r.get("failed")]
    rows = [r for r in rows if not r.get("failed")]
    print("| log | seed | " + " | ".join(KEYS) + " |")
    print("|---|---|" + "---|" * len(KEYS))
    for r in sorted(rows, key=lambda r: (name(r), r["seed"])):
        cells = " | ".join(str(round(r[k], 3)) if k in r else "-" for k in KEYS)
        print(f"| {name(r)} | {r['seed']} | {cells} |")
    for r in failed:
        print(f"FAILED {r['log']} seed {r['seed']}")
    if rows:
        worst = {k: (max if k in HIGHEST_IS_WORST else min)(r[k] for r in rows if k in r)
                 for k in KEYS if any(k in r for r in rows)}
        print("worst " + " ".join(f"{k}={round(v, 3)}" for k, v in worst.items()))
    met = sum(meets_targets(r) for r in rows)
    print(f"runs meeting every mapping target: {met} of {len(rows) + len(failed)}")
    if any("diagnosis" in r for r in rows):
        print_breakdown([r for r in rows if "diagnosis" in r])


def print_breakdown(rows):
    """Per log, over its runs: unreused revisit frames by category, the share of revisit
    frames with a right old location among the candidates, and the false edges by stage, with
    how many of them lie beyond three of their own standard deviations (an overconfident
    match rather than the uncertainty model's tail)."""
    logs = sorted({name(r) for r in rows})
    categories = sorted({c for r in rows for c in r["diagnosis"]["categories"]})
    print()
    print("| log | runs | revisits | not reused | retrieved | " + " | ".join(categories)
          + " | false edges by stage |")
    print("|---|---|---|---|---|" + "---|" * len(categories) + "---|")
    for log in logs:
        runs = [r["diagnosis"] for r in rows if name(r) == log]
        counts = {c: sum(d["categories"].get(c, 0) for d in runs) for c in categories}
        stages, beyond = {}, {}
        for d in runs:
            for edge in d["false_edges"]:
                kind = edge["kind"]
                stages[kind] = stages.get(kind, 0) + 1
                beyond[kind] = beyond.get(kind, 0) + beyond_three_sigma(edge)
        retrieved = sum(d["retrieved_share"] for d in runs) / len(runs)
        print(f"| {log} | {len(runs)} | {sum(d['revisits'] for d in runs)} | "
              f"{sum(d['not_reused'] for d in runs)} | {retrieved:.2f} | "
              + " | ".join(str(counts[c]) for c in categories)
              + f" | {', '.join(f'{k} {v} ({beyond[k]} beyond 3σ)' for k, v in sorted(stages.items())) or '-'} |")


def beyond_three_sigma(edge):
    """True when a false edge's error exceeds three of its own standard deviations, in
    translation or in heading (False for runs that do not report them)."""
    sigma_m, sigma_deg = edge.get("sigma_m"), edge.get("sigma_deg")
    if not sigma_m or not sigma_deg:
        return False
    return edge["error_m"] > 3 * sigma_m or edge["error_deg"] > 3 * sigma_deg


if __name__ == "__main__":
    main()
