#!/usr/bin/env python3
"""The authors' Feature2D-ORB scan matcher (OpenPlaceRecognition's
`Feature2DGlobalRegistrationPipeline` with ORB, Python over OpenCV 4) on exported Table IV
pairs, for timing our matcher against it on the same pairs in one run.

    prism-topomap bench matching --worlds procedural:1 --export PAIRS
    pip install numpy "opencv-python-headless<5"
    python3 scripts/opencv_orb_baseline.py PAIRS
    python3 scripts/opencv_orb_baseline.py PAIRS --ours target/release/prism-topomap --rounds 3

With `--ours BIN`, each round runs `BIN bench matching --worlds WORLD` (the world the pairs
were exported from, `--world`, default procedural:1) and then this matcher, and prints our
Feature2D-ORB row beside theirs, so both are timed on the machine at the same moment.

It is written from the description in ../shared/paper/REFERENCE_IMPL.md, section 2: the
image of the obstacles (2x2 dilation, 3x3 Gaussian blur of sigma 0.5), OpenCV's default ORB,
FLANN LSH 2-NN with the 0.8 ratio test, the outlier loop of Algorithm 1 with its thresholds
in pixels, the Lu-Milios rigid fit and the score `good / (good + bad) * IoU^0.25` of a forward
warp (section 2.6). As for our matcher in `bench matching`, the location's features are
computed beforehand; a pair's time is the current grid's image and features, the matching,
Algorithm 1 and the score. OpenCV runs on one thread (`--threads` to change), as each of our
pairs does.

A pair is correct when the estimate is within 0.5 m of the true transform (Table IV);
recall is over the pairs whose true IoU is above 0.5 (and 0.25). The script prints one line
per matcher variant: returned, correct, precision, recall@IoU>0.5, recall@IoU>0.25 and the
median milliseconds a pair.
"""

import argparse
import csv
import statistics
import subprocess
import sys
import time
from pathlib import Path

try:
    import cv2
    import numpy as np
except ImportError as missing:
    sys.exit(f"{missing}: pip install numpy 'opencv-python-headless<5'")

RESOLUTION = 0.1  # metres a cell, as exported
OUTLIER_THRESHOLDS_M = [2.5, 1.0, 0.5, 0.25, 0.25]
MIN_MATCHES = 5
RATIO = 0.8
SCORE_THRESHOLD = 0.6  # the mapping configuration's ORB threshold
CORRECT_DISTANCE = 0.5  # metres, Table IV
FLANN_INDEX_LSH = 6


def occupancy(path):
    """Labels of an exported grid image: 0 unknown (grey 128), 1 free (255), 2 occupied (0)."""
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if grey is None:
        sys.exit(f"cannot read {path}")
    labels = np.zeros(grey.shape, np.uint8)
    labels[grey == 255] = 1
    labels[grey == 0] = 2
    return labels


def wall_image(labels):
    """Section 2.2: obstacles 255, dilated by a 2x2 kernel, blurred 3x3 with sigma 0.5."""
    image = np.where(labels == 2, 255, 0).astype(np.uint8)
    image = cv2.dilate(image, np.ones((2, 2), np.uint8))
    return cv2.GaussianBlur(image, (3, 3), 0.5)


def rigid_fit(src, dst):
    """Least-squares rotation and translation (no scale) taking src to dst, (col, row)."""
    ps, qs = src.mean(axis=0), dst.mean(axis=0)
    p, q = src - ps, dst - qs
    sxx, syy = (p[:, 0] * q[:, 0]).sum(), (p[:, 1] * q[:, 1]).sum()
    sxy, syx = (p[:, 0] * q[:, 1]).sum(), (p[:, 1] * q[:, 0]).sum()
    alpha = np.arctan2(sxy - syx, sxx + syy)
    c, s = np.cos(alpha), np.sin(alpha)
    rotation = np.array([[c, -s], [s, c]])
    return alpha, qs - rotation @ ps


def algorithm_1(src, dst, thresholds):
    """Section 2.5: fit, drop pairs above the next threshold, until every residual is under
    the finest; the estimate is fitted on the pairs at the start of the last iteration."""
    for threshold in thresholds:
        if len(src) < MIN_MATCHES:
            return None
        alpha, t = rigid_fit(src, dst)
        c, s = np.cos(alpha), np.sin(alpha)
        moved = src @ np.array([[c, s], [-s, c]]) + t
        errors = np.linalg.norm(moved - dst, axis=1)
        start = (src, dst)
        if errors.max() < thresholds[-1]:
            break
        keep = errors < threshold
        src, dst = src[keep], dst[keep]
    return rigid_fit(*start)


def score(reference, candidate, alpha, t_col, t_row):
    """Section 2.6: forward warp of the reference's free then wall cells, IoU of the known
    cells, walls near walls (7x7) against walls on clearly free space, both ways."""
    size = candidate.shape[0]
    warped = np.zeros_like(candidate)
    c, s = np.cos(alpha), np.sin(alpha)
    for label in (1, 2):
        rows, cols = np.nonzero(reference == label)
        i = (c * rows + s * cols + t_row).astype(np.int64)
        j = (-s * rows + c * cols + t_col).astype(np.int64)
        inside = (i >= 0) & (i < size) & (j >= 0) & (j < size)
        warped[i[inside], j[inside]] = label
    kernel = np.ones((7, 7), np.uint8)
    wall_ref, free_ref = warped == 2, warped == 1
    wall_cand, free_cand = candidate == 2, candidate == 1
    near_ref = cv2.dilate(wall_ref.astype(np.uint8), kernel).astype(bool)
    near_cand = cv2.dilate(wall_cand.astype(np.uint8), kernel).astype(bool)
    known_ref, known_cand = wall_ref | free_ref, wall_cand | free_cand
    union = (known_ref | known_cand).sum()
    iou = (known_ref & known_cand).sum() / union if union else 0.0
    good = (near_cand & wall_ref).sum()
    bad = (free_cand & ~near_cand & wall_ref).sum() + (free_ref & ~near_ref & wall_cand).sum()
    if good + bad == 0:
        return float("nan")
    return good / (good + bad) * iou**0.25


def metric(alpha, t_col, t_row, size):
    """Pixel transform to the metric pose of the current grid in the location's frame
    (row = x, column = y, about the grid's centre)."""
    centre = size / 2 - 0.5
    c, s = np.cos(alpha), np.sin(alpha)
    # dst - centre = R(alpha) (src - centre) + R(alpha) centre + t - centre, in (col, row).
    d_col = c * centre - s * centre + t_col - centre
    d_row = s * centre + c * centre + t_row - centre
    return d_row * RESOLUTION, d_col * RESOLUTION, -alpha


class Matcher:
    def __init__(self):
        self.orb = cv2.ORB_create()
        self.flann = cv2.FlannBasedMatcher(
            dict(algorithm=FLANN_INDEX_LSH, table_number=6, key_size=12, multi_probe_level=1),
            dict(checks=50),
        )
        self.thresholds = [m / RESOLUTION for m in OUTLIER_THRESHOLDS_M]

    def features(self, labels):
        return self.orb.detectAndCompute(wall_image(labels), None)

    def infer(self, reference, candidate, candidate_features):
        """(alpha, t_col, t_row, score) of the reference grid in the candidate's pixels."""
        keys_ref, des_ref = self.features(reference)
        keys_cand, des_cand = candidate_features
        if des_ref is None or des_cand is None or len(des_ref) < 2 or len(des_cand) < 2:
            return None
        src, dst = [], []
        for pair in self.flann.knnMatch(des_ref, des_cand, k=2):
            if len(pair) == 2 and pair[0].distance < RATIO * pair[1].distance:
                src.append(keys_ref[pair[0].queryIdx].pt)
                dst.append(keys_cand[pair[0].trainIdx].pt)
        if len(src) < MIN_MATCHES:
            return None
        fit = algorithm_1(np.array(src), np.array(dst), self.thresholds)
        if fit is None:
            return None
        alpha, (t_col, t_row) = fit
        return alpha, t_col, t_row, score(reference, candidate, alpha, t_col, t_row)


def opencv_rows(pairs, limit):
    """Our `bench matching` pairs through the OpenCV matcher: one CSV row per variant."""
    with open(pairs / "pairs.csv") as f:
        rows = list(csv.DictReader(f))[:limit]
    if not rows:
        sys.exit(f"no pairs in {pairs / 'pairs.csv'}")
    matcher = Matcher()
    outcomes = {"OpenCV Feature2D-ORB": [], "OpenCV Feature2D-ORB score>=0.6": []}
    for row in rows:
        location = occupancy(pairs / row["location_png"])
        current = occupancy(pairs / row["current_png"])
        location_features = matcher.features(location)
        started = time.perf_counter()
        result = matcher.infer(current, location, location_features)
        ms = (time.perf_counter() - started) * 1e3
        truth = np.array([float(row["x"]), float(row["y"])])
        estimate = None if result is None else metric(*result[:3], current.shape[0])
        correct = estimate is not None and np.hypot(*(np.array(estimate[:2]) - truth)) < CORRECT_DISTANCE
        iou = float(row["iou"])
        accepted = result is not None and result[3] >= SCORE_THRESHOLD
        outcomes["OpenCV Feature2D-ORB"].append((result is not None, correct, iou, ms))
        outcomes["OpenCV Feature2D-ORB score>=0.6"].append((accepted, correct and accepted, iou, ms))
    lines = []
    for name, results in outcomes.items():
        returned = sum(r for r, _, _, _ in results)
        correct = sum(c for _, c, _, _ in results)

        def recall(threshold):
            chosen = [c for _, c, iou, _ in results if iou > threshold]
            return sum(chosen) / len(chosen) if chosen else 0.0

        precision = correct / returned if returned else 0.0
        median = statistics.median(ms for *_, ms in results)
        lines.append(
            f"{name},{len(results)},{returned},{correct},{precision:.3f},"
            f"{recall(0.5):.3f},{recall(0.25):.3f},{median:.2f}"
        )
    return lines


def our_row(binary, world):
    """Our Feature2D-ORB row of `bench matching`, as this script's CSV."""
    table = subprocess.run(
        [binary, "bench", "matching", "--worlds", world],
        capture_output=True, text=True, check=True,
    ).stdout
    for line in table.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == "Feature2D-ORB":
            precision, recall_05, recall_025, returned, ms = cells[1:6]
            return f"ours Feature2D-ORB,,{returned},,{precision},{recall_05},{recall_025},{ms}"
    sys.exit(f"no Feature2D-ORB row in the output of {binary} bench matching")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pairs", type=Path, help="folder written by `bench matching --export`")
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (default 1)")
    parser.add_argument("--limit", type=int, help="only the first N pairs")
    parser.add_argument("--ours", help="our prism-topomap binary, run before each round")
    parser.add_argument("--world", default="procedural:1", help="the pairs' world (with --ours)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds (default 1)")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    print("round,method,pairs,returned,correct,precision,recall_iou_0.5,recall_iou_0.25,ms_median")
    for round in range(1, args.rounds + 1):
        lines = [our_row(args.ours, args.world)] if args.ours else []
        lines += opencv_rows(args.pairs, args.limit)
        for line in lines:
            print(f"{round},{line}", flush=True)


if __name__ == "__main__":
    main()
