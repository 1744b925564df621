#!/usr/bin/env python3
"""Sweeps the loop-closure acceptance thresholds over the ORB matcher's Table IV pairs.

Reads the CSVs that `cargo run --release -p prism-eval --example orb_pairs WORLD SEEDS` writes
(one per world) and, for every combination of minimum score, minimum strict wall agreement,
maximum ambiguity and minimum inliers, counts the accepted matches, the wrong ones among them
(farther than 0.5 m from the truth, as in Table IV) and the recall of the pairs with IoU > 0.5.
Every match must also pass the mapper's odometry drift gate (`mapper/gates.rs`): within
`drift_offset + heading_drift * travelled * sqrt(elapsed)` metres (the mapper: heading_drift = odometry_heading_std / sqrt(3)) of the pair's odometry guess.
Prints the Pareto front: each row is the best recall at a precision above the row before.

Usage: scripts/acceptance_sweep.py [--drift-offset M] [--heading-drift K] pairs-*.csv
(defaults: the mapper's, 2.0 m and 0.015; --heading-drift inf turns the gate off)
"""
import argparse
import csv
import itertools
import math

CORRECT_DISTANCE = 0.5
SCORES = [0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9]
STRICT = [0.85, 0.9, 0.91, 0.92, 0.93, 0.95, 0.97]
AMBIGUITY = [0.7, 0.8, 0.9, 1.01]
INLIERS = [0, 10, 20]


def load(paths, drift_offset, heading_drift):
    pairs, returned = 0, []
    for path in paths:
        for row in csv.DictReader(open(path)):
            pairs += 1
            high = float(row["iou"]) > 0.5
            root_elapsed = math.sqrt(max(float(row["elapsed_s"]), 0.0))
            run = float(row["travelled_m"]) * root_elapsed
            tolerance = math.inf if math.isinf(heading_drift) else drift_offset + heading_drift * run
            if row["result"] != "ok" or not float(row["from_guess_m"]) <= tolerance:
                returned.append(None if not high else ("miss",))
                continue
            returned.append((
                high,
                float(row["error_m"]) < CORRECT_DISTANCE,
                float(row["score"]),
                float(row["strict"]),
                float(row["ambiguity"]),
                int(row["inliers"]),
            ))
    return pairs, returned


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--drift-offset", type=float, default=2.0)
    parser.add_argument("--heading-drift", type=float, default=0.015)
    parser.add_argument("csv", nargs="+")
    args = parser.parse_args()
    pairs, rows = load(args.csv, args.drift_offset, args.heading_drift)
    high = sum(1 for r in rows if r is not None and r[0] in (True, "miss"))
    matches = [r for r in rows if r is not None and len(r) == 6]
    results = []
    for score, strict, ambiguity, inliers in itertools.product(SCORES, STRICT, AMBIGUITY, INLIERS):
        accepted = [r for r in matches
                    if r[2] >= score and r[3] >= strict and r[4] <= ambiguity and r[5] >= inliers]
        if not accepted:
            continue
        wrong = sum(1 for r in accepted if not r[1])
        recall = sum(1 for r in accepted if r[0] and r[1]) / max(high, 1)
        results.append((1 - wrong / len(accepted), recall, score, strict, ambiguity, inliers,
                        wrong, len(accepted)))
    results.sort(key=lambda r: (-r[1], -r[0]))
    print(f"{pairs} pairs, {high} with IoU > 0.5, {len(matches)} returned")
    print("| precision | recall@IoU>0.5 | min score | min strict | max ambiguity | min inliers | wrong | accepted |")
    print("|---|---|---|---|---|---|---|---|")
    best = -1.0
    for r in results:
        if r[0] > best:
            best = r[0]
            print("| %.3f | %.3f | %.2f | %.2f | %.2f | %d | %d | %d |" % r)


if __name__ == "__main__":
    main()
