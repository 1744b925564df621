#!/usr/bin/env python3
"""How well the tracked pose's fits know their basin, against a corrected CARMEN log's
reference poses.

Usage:
    prism-topomap map LOG --noise large --seed S --out RUN -vvv 2> RUN.log
    scripts/basin_check.py LOG RUN RUN.log

Reads the `basin of the fit` trace lines of RUN.log (`mapper::switch`, `-vvv`), the locations'
creation frames from RUN/graph.json and the reference poses from the log's FLASER lines (the
frame index of the trace is the FLASER line's index, as in `tools/check_log_run.py`). A fit is
wrong when it lies more than 10 degrees or 1 m from the reference pose of the frame in the
location's creation frame (the false-edge limits). Prints, for right and wrong fits, with and
without feature pairs: how many, their profiles' median heading spread, how many the profile
refutes (a pose of the window more likely by 2 dl > chi2_3(0.99) = 11.345) and how many of those
the profile's most likely pose brings nearer the reference.
"""
import json
import math
import re
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "shared" / "tools"))
from check_log_run import load_ref, rel, wrap  # noqa: E402

LINE = re.compile(
    r"frame (\d+): basin of the fit in (\d+) at Pose2 \{ x: (\S+), y: (\S+), theta: (\S+) \} "
    r"\((\d+) inliers\): σ (\S+) m, (\S+) rad; best offset \[(\S+), (\S+), (\S+)\] \(\+(\S+)\)")
CHI_SQUARE_3_99 = 11.345


def error(pose, truth):
    """Heading error (degrees) and position error (metres)."""
    return (abs(math.degrees(wrap(pose[2] - truth[2]))),
            math.hypot(pose[0] - truth[0], pose[1] - truth[1]))


def wrong(heading, position):
    return heading > 10.0 or position > 1.0


def main(log, run, trace):
    ref = load_ref(log)
    graph = json.load(open(Path(run) / "graph.json"))
    created = {l["id"]: l["created_at_frame"] for l in graph["locations"]}
    fits = []
    for line in open(trace, errors="replace"):
        m = LINE.search(line)
        if not m or int(m[2]) not in created or int(m[1]) >= len(ref):
            continue
        frame, location = int(m[1]), int(m[2])
        pose = tuple(float(m[i]) for i in (3, 4, 5))
        offset = tuple(float(m[i].rstrip(",")) for i in (9, 10, 11))
        truth = rel(ref[created[location]], ref[frame])
        best = tuple(p + o for p, o in zip(pose, offset))
        fits.append({
            "features": int(m[6]) > 0,
            "heading_std": math.degrees(float(m[8])),
            "refuted": 2.0 * float(m[12]) > CHI_SQUARE_3_99,
            "wrong": wrong(*error(pose, truth)),
            "nearer": sum(w * e for w, e in zip((1.0, 10.0), error(best, truth)))
            < sum(w * e for w, e in zip((1.0, 10.0), error(pose, truth))),
        })
    print("| fits | feature pairs | n | median profile σθ (deg) | refuted | refuted, best pose nearer |")
    print("|---|---|---|---|---|---|")
    for is_wrong in (False, True):
        for features in (True, False):
            group = [f for f in fits if f["wrong"] == is_wrong and f["features"] == features]
            if not group:
                continue
            refuted = [f for f in group if f["refuted"]]
            spread = statistics.median(f["heading_std"] for f in group)
            print(f"| {'wrong' if is_wrong else 'right'} | {'yes' if features else 'no'} | "
                  f"{len(group)} | {spread:.2f} | {len(refuted)} | "
                  f"{sum(f['nearer'] for f in refuted)} |")


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
