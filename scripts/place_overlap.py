#!/usr/bin/env python3
"""How much of what a query saw its matching frames saw too, against whether it was retrieved.

Usage: scripts/place_overlap.py QUERIES_CSV LOG_FOLDER [--fused METRES] [--cell METRES]

QUERIES_CSV is written by `prism-topomap bench place-logs --queries-csv FILE` (one row per
query: log, retrieval, frame, rank of the first matching frame, ...). For every query the
script takes the walls seen over the last `--fused` metres of travel (default 5, as
`--fusion-path 5`), placed by the log's reference poses (the FLASER poses of a corrected
CARMEN log, beams spread over 180°), as a set of `--cell` cells (default 0.2 m), and the
same for each matching frame of the protocol (more than 10 m of travel back, within 5 m).
Its overlap is the largest share of its cells that a matching frame's set holds too, over its
40 nearest matching frames: what any descriptor of the two could have in common. The frames
are the reader's (FLASER lines it would drop are dropped here too), and each query's reference
pose in the CSV is checked against the log's. Prints, per log and retrieval and pooled, the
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
# Returns beyond this are dropped, as the default `grid.max_range` drops them, metres.
MAX_RANGE = 15.0
# The overlap is taken over the matching frames nearest the query, at most this many (all of
# them would make the dense logs slow).
NEAREST_POSITIVES = 40


def read_log(path):
    """Reference poses and ranges of the FLASER lines that the mapper's CARMEN reader keeps
    (the same checks, so that frame k here is its frame k), in order."""
    with open(path, "rb") as f:
        gzipped = f.read(2) == b"\x1f\x8b"
    opener = gzip.open if gzipped else open
    poses, scans = [], []
    try:
        with opener(path, "rt", errors="replace") as f:
            for line in f:
                scan = parse_flaser(line.split())
                if scan is not None:
                    poses.append(scan[0])
                    scans.append(scan[1])
    except (EOFError, OSError) as error:
        print(f"note: {path}: read up to a damaged end ({error})")
    return poses, scans


def parse_flaser(fields):
    """`((x, y, theta), ranges)` of a FLASER line, or None where the reader drops it."""
    if not fields or fields[0] != "FLASER":
        return None
    try:
        n = int(fields[1])
        if not 0 < n <= 10000:
            return None
        ranges = [float(v) for v in fields[2 : 2 + n]]
        numbers = [float(v) for v in fields[2 + n : 9 + n]]
    except (ValueError, IndexError):
        return None
    if len(ranges) < n or len(numbers) < 7:
        return None
    x, y, theta, stamp = numbers[0], numbers[1], numbers[2], numbers[6]
    if not all(math.isfinite(v) for v in (x, y, theta, stamp)):
        return None
    return (x, y, theta), ranges


def wall_cells(pose, ranges, cell):
    """The cells of a scan's returns, the beams over 180° as the reader spreads them."""
    x, y, theta = pose
    n = len(ranges)
    increment = math.pi / (n - 1) if n % 2 == 1 and n > 1 else math.pi / n
    cells = set()
    for i, r in enumerate(ranges):
        if not 0.0 < r < MAX_RANGE:
            continue
        a = theta - math.pi / 2 + increment * i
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
        listed = (float(row["x"]), float(row["y"]))
        if math.dist(listed, poses[frame][:2]) > 1e-3:
            raise SystemExit(f"{name}: frame {frame} is at {listed} in the CSV, {poses[frame][:2]} in the log")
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
