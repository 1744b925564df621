#!/usr/bin/env python3
"""How much of what a query saw its matching frames saw too, against whether it was retrieved.

Usage: scripts/place_overlap.py QUERIES_CSV LOG_FOLDER [--fused METRES] [--cell METRES]

QUERIES_CSV is written by `prism-topomap bench place-logs --queries-csv FILE` (one row per
query: log, retrieval, frame, rank of the first matching frame, ...). For every query the
script takes the walls seen over the last `--fused` metres of travel (default 5, as
`--fusion-path 5`), placed by the log's reference poses (the FLASER poses of a corrected
CARMEN log, beams spread over 180°), as a set of `--cell` cells (default 0.2 m), and the
same for each matching frame of the protocol (more than 10 m of travel back, within 5 m).
Its overlap is the largest share of its cells that a matching frame's set holds too: what any
descriptor of the two could have in common. Prints, per log and retrieval and pooled, the
queries and their AR@5 by overlap band.
"""

import argparse
import collections
import csv
import gzip
import math
import os

MIN_TRAVEL_BACK = 10.0
MATCH_DISTANCE = 5.0
MAX_RANGE = 15.0
# The nearest matching frames whose overlap is computed (the best one is nearly always
# among them; all of them would make the dense logs slow).
NEAREST_POSITIVES = 40


def read_log(path):
    """Reference poses and ranges of the FLASER lines, in order."""
    opener = gzip.open if path.endswith(".gz") else open
    poses, scans = [], []
    with opener(path, "rt", errors="replace") as f:
        for line in f:
            fields = line.split()
            if not fields or fields[0] != "FLASER":
                continue
            try:
                n = int(fields[1])
                ranges = [float(v) for v in fields[2 : 2 + n]]
                x, y, theta = (float(v) for v in fields[2 + n : 5 + n])
            except (ValueError, IndexError):
                continue
            poses.append((x, y, theta))
            scans.append(ranges)
    return poses, scans


def wall_cells(pose, ranges, cell):
    x, y, theta = pose
    n = len(ranges)
    cells = set()
    for i, r in enumerate(ranges):
        if not 0.0 < r < MAX_RANGE:
            continue
        a = theta - math.pi / 2 + math.pi * i / max(1, n - 1)
        cells.add((math.floor((x + r * math.cos(a)) / cell), math.floor((y + r * math.sin(a)) / cell)))
    return cells


def fused_cells(poses, scans, fused, cell):
    path = [0.0]
    for k in range(1, len(poses)):
        path.append(path[-1] + math.dist(poses[k][:2], poses[k - 1][:2]))
    single = [wall_cells(p, s, cell) for p, s in zip(poses, scans)]
    out, first = [], 0
    for k in range(len(poses)):
        while path[k] - path[first] > fused:
            first += 1
        merged = set()
        for j in range(first, k + 1):
            merged |= single[j]
        out.append(merged)
    return path, out


def overlap(query, poses, path, cells):
    positives = [
        k
        for k in range(query)
        if path[query] - path[k] > MIN_TRAVEL_BACK
        and math.dist(poses[k][:2], poses[query][:2]) <= MATCH_DISTANCE
    ]
    positives.sort(key=lambda k: math.dist(poses[k][:2], poses[query][:2]))
    seen = cells[query]
    if not seen:
        return 0.0
    return max((len(seen & cells[k]) / len(seen) for k in positives[:NEAREST_POSITIVES]), default=0.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("queries_csv")
    parser.add_argument("log_folder")
    parser.add_argument("--fused", type=float, default=5.0)
    parser.add_argument("--cell", type=float, default=0.2)
    args = parser.parse_args()
    rows = list(csv.DictReader(open(args.queries_csv)))
    bands = collections.defaultdict(lambda: collections.defaultdict(lambda: [0, 0]))
    logs = {}
    for row in rows:
        name = row["log"]
        if name not in logs:
            poses, scans = read_log(os.path.join(args.log_folder, name))
            path, cells = fused_cells(poses, scans, args.fused, args.cell)
            logs[name] = (poses, path, cells, {})
        poses, path, cells, memo = logs[name]
        frame = int(row["frame"])
        if frame >= len(poses):
            raise SystemExit(f"{name}: frame {frame} beyond its {len(poses)} FLASER lines")
        if frame not in memo:
            memo[frame] = overlap(frame, poses, path, cells)
        band = min(int(memo[frame] * 5), 4)
        hit = row["first_hit_rank"] != "" and int(row["first_hit_rank"]) < 5
        for key in ((name, row["retrieval"]), ("pooled", row["retrieval"])):
            bands[key][band][0] += 1
            bands[key][band][1] += hit
    labels = [f"{b / 5:.1f}–{(b + 1) / 5:.1f}" for b in range(5)]
    print("| log | retrieval | " + " | ".join(f"overlap {l}" for l in labels) + " |")
    print("|---|---|" + "---|" * len(labels))
    for (name, retrieval), by_band in sorted(bands.items(), key=lambda kv: (kv[0][0] == "pooled", kv[0])):
        cells_text = []
        for b in range(5):
            n, h = by_band[b]
            cells_text.append(f"{n}: {h / n:.2f}" if n else "–")
        print(f"| {name} | {retrieval} | " + " | ".join(cells_text) + " |")
    print("\neach cell: queries in the band: their AR@5")


if __name__ == "__main__":
    main()
