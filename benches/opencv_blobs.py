#!/usr/bin/env python3
"""OpenCV baseline for `cargo bench --bench vision`: the same task on the same frame.

Usage:
    opencv_blobs.py FRAME.png --colors SPEC[,SPEC...] [--repeat N] [--warmup N] [--min-area A]

SPEC is NAME:HMIN-HMAX:SMIN:VMIN, the form servocell's ColorClass prints
(hue in degrees, may wrap through 0; saturation and value in [0, 1]).

Each timed repetition does, on the already decoded frame:
    cv2.cvtColor(BGR -> HSV)                      once
    cv2.inRange per colour                        (two ranges OR-ed when the hue wraps)
    cv2.connectedComponentsWithStats(mask, 8)     per colour
    drop components smaller than --min-area       per colour
Single thread (cv2.setNumThreads(1)); timed with time.perf_counter.
connectedComponentsWithStats runs with the labelling algorithm (CCL_*) that
is fastest on this frame, chosen by a short trial before timing, so that
the comparison is against OpenCV at its best (the default algorithm is
several times slower with stats in OpenCV 5).
Prints one JSON object: opencv version, algorithm, repeat, median_ms,
p99_ms, min_ms, blobs ([{color, centroid: [u, v], area}]).
"""

import argparse
import json
import math
import sys
import time

import cv2
import numpy as np


def parse_spec(spec):
    name, hue, s_min, v_min = spec.split(":")
    h_min, h_max = (float(x) for x in hue.split("-"))
    return name, h_min, h_max, float(s_min), float(v_min)


def hsv_ranges(h_min, h_max, s_min, v_min):
    """OpenCV 8-bit HSV bounds (H in 0..179 = degrees / 2)."""
    s_lo = int(math.ceil(s_min * 255.0))
    v_lo = int(math.ceil(v_min * 255.0))
    lo_h = int(math.ceil(h_min / 2.0))
    hi_h = int(math.floor(h_max / 2.0))
    if h_min <= h_max:
        spans = [(lo_h, min(hi_h, 179))]
    else:
        spans = [(lo_h, 179), (0, hi_h)]
    return [
        (np.array([a, s_lo, v_lo], np.uint8), np.array([b, 255, 255], np.uint8))
        for a, b in spans
    ]


def masks(hsv, colours):
    for name, ranges in colours:
        mask = cv2.inRange(hsv, ranges[0][0], ranges[0][1])
        for lo, hi in ranges[1:]:
            mask = cv2.bitwise_or(mask, cv2.inRange(hsv, lo, hi))
        yield name, mask


def fastest_algorithm(bgr, colours, trials=60):
    """The CCL_* algorithm with the lowest median time on this frame's masks."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    all_masks = [mask for _, mask in masks(hsv, colours)]
    best = None
    for name in ("CCL_DEFAULT", "CCL_WU", "CCL_GRANA", "CCL_BOLELLI", "CCL_SAUF", "CCL_BBDT", "CCL_SPAGHETTI"):
        if not hasattr(cv2, name):
            continue
        algorithm = getattr(cv2, name)
        times = []
        for _ in range(trials):
            start = time.perf_counter()
            for mask in all_masks:
                cv2.connectedComponentsWithStatsWithAlgorithm(mask, 8, cv2.CV_32S, algorithm)
            times.append(time.perf_counter() - start)
        times.sort()
        if best is None or times[trials // 2] < best[1]:
            best = (name, times[trials // 2], algorithm)
    return best[0], best[2]


def detect(bgr, colours, min_area, algorithm):
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    found = []
    for name, mask in masks(hsv, colours):
        n, _labels, stats, centroids = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask, 8, cv2.CV_32S, algorithm
        )
        for i in range(1, n):
            area = int(stats[i, cv2.CC_STAT_AREA])
            if area >= min_area:
                found.append((name, centroids[i], area))
    return found


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("frame")
    parser.add_argument("--colors", required=True)
    parser.add_argument("--repeat", type=int, default=2000)
    parser.add_argument("--warmup", type=int, default=100)
    parser.add_argument("--min-area", type=int, default=6)
    args = parser.parse_args()

    cv2.setNumThreads(1)
    bgr = cv2.imread(args.frame, cv2.IMREAD_COLOR)
    if bgr is None:
        sys.exit(f"cannot read {args.frame}")
    colours = []
    for spec in args.colors.split(","):
        name, h_min, h_max, s_min, v_min = parse_spec(spec)
        colours.append((name, hsv_ranges(h_min, h_max, s_min, v_min)))

    algorithm_name, algorithm = fastest_algorithm(bgr, colours)
    for _ in range(args.warmup):
        detect(bgr, colours, args.min_area, algorithm)
    times_ms = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        found = detect(bgr, colours, args.min_area, algorithm)
        times_ms.append((time.perf_counter() - start) * 1e3)
    times_ms.sort()
    n = len(times_ms)
    median = times_ms[n // 2] if n % 2 else (times_ms[n // 2 - 1] + times_ms[n // 2]) / 2
    p99 = times_ms[max(1, math.ceil(0.99 * n)) - 1]
    print(
        json.dumps(
            {
                "opencv": cv2.__version__,
                "algorithm": algorithm_name,
                "repeat": n,
                "median_ms": median,
                "p99_ms": p99,
                "min_ms": times_ms[0],
                "blobs": [
                    {"color": name, "centroid": [float(c[0]), float(c[1])], "area": area}
                    for name, c, area in found
                ],
            }
        )
    )


if __name__ == "__main__":
    main()
