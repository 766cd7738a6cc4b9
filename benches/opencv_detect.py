"""The OpenCV pipeline a user would write instead of `ibcdmp detect`.

Per frame: HSV thresholds of the preset's colour ranges (red's hue wraps
through 0: two ranges), an opening then a closing of each mask (5x5), the
outer contours, the largest of each cube colour's fitted with minAreaRect
and the cup's with minEnclosingCircle, and each centre back-projected
through the same camera model as ours (a pinhole, the camera's pose in the
base frame) onto the cube's top plane z = edge or the rim's plane z = height.
No white balance, highlights, fringe or confidence: only the work such a
pipeline does, timed on one thread.

Run by `ibcdmp bench --peers PYTHON` (and `bench --detect --peers PYTHON`)
with a job file it writes (the bench's frames as PNG files, each with its
camera, and the preset's ranges). It stays alive for the whole bench, so
that ibcdmp can time its passes and ours alternately, each pair a moment
apart (the machine's speed drifts between pairs, hardly within one). Its
lines, each one JSON object:
- first, after an untimed pass over the frames: each frame's centres (m;
  null where none);
- then, for each line `pass` read on stdin: one timed pass, each frame once
  (decoded frames in memory), as `times_ms`.
It exits at the end of stdin.
"""

import argparse
import json
import os
import sys
import time

os.environ["OMP_NUM_THREADS"] = "1"

import cv2  # noqa: E402
import numpy as np  # noqa: E402

KERNEL = np.ones((5, 5), np.uint8)
COLOURS = ("red", "orange", "blue")


def hsv_ranges(hue, saturation, value):
    """A preset range (degrees, 0..1) as OpenCV's (H 0..180, S and V 0..255)."""
    lo_h, hi_h = hue[0] / 2.0, hue[1] / 2.0
    s = (round(saturation[0] * 255), round(saturation[1] * 255))
    v = (round(value[0] * 255), round(value[1] * 255))
    pairs = [(lo_h, hi_h)] if lo_h <= hi_h else [(lo_h, 180), (0, hi_h)]
    return [
        (np.array([h0, s[0], v[0]], np.uint8), np.array([min(h1, 180), s[1], v[1]], np.uint8))
        for h0, h1 in pairs
    ]


def mask_of(hsv, ranges):
    mask = cv2.inRange(hsv, *ranges[0])
    for lo, hi in ranges[1:]:
        mask |= cv2.inRange(hsv, lo, hi)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, KERNEL)
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, KERNEL)


def largest_contour(mask):
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return max(contours, key=cv2.contourArea) if contours else None


def back_project(camera, pixel, height):
    """Where the ray through `pixel` meets z = height (base frame), as camera.rs does."""
    d = camera["rotation"] @ np.array(
        [(pixel[0] - camera["cx"]) / camera["fx"], (pixel[1] - camera["cy"]) / camera["fy"], 1.0]
    )
    o = camera["translation"]
    t = (height - o[2]) / d[2]
    return None if t <= 0 else [float(o[0] + t * d[0]), float(o[1] + t * d[1])]


def detect(bgr, camera, job):
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    found = []
    for name in COLOURS:
        cube = job["cubes"][name]
        contour = largest_contour(mask_of(hsv, cube["ranges"]))
        if contour is None:
            found.append(None)
            continue
        (u, v), _, _ = cv2.minAreaRect(contour)
        # OpenCV's pixel centres are whole numbers, ours half-integers.
        found.append(back_project(camera, (u + 0.5, v + 0.5), cube["edge"]))
    cup = job["cup"]
    contour = largest_contour(mask_of(hsv, cup["ranges"]))
    if contour is None:
        found.append(None)
    else:
        (u, v), _ = cv2.minEnclosingCircle(contour)
        found.append(back_project(camera, (u + 0.5, v + 0.5), cup["height"]))
    return found


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--input", required=True, help="the job file ibcdmp bench --peers writes")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    with open(args.input) as f:
        job = json.load(f)
    for name in COLOURS:
        c = job["cubes"][name]
        c["ranges"] = hsv_ranges(c["hue"], c["saturation"], c["value"])
    cup = job["cup"]
    cup["ranges"] = hsv_ranges(cup["hue"], cup["saturation"], cup["value"])
    frames = []
    for frame in job["frames"]:
        bgr = cv2.imread(frame["path"], cv2.IMREAD_COLOR)
        if bgr is None:
            sys.exit(f"cannot read frame {frame['path']}")
        camera = dict(frame["camera"])
        camera["rotation"] = np.array(camera["rotation"], dtype=np.float64)
        camera["translation"] = np.array(camera["translation"], dtype=np.float64)
        frames.append((bgr, camera))
    # As ibcdmp times ours: a pass untimed, then passes of every frame once
    # (no frame follows itself).
    found = [detect(bgr, camera, job) for bgr, camera in frames]
    print(json.dumps({"found": found}), flush=True)
    for line in sys.stdin:
        if line.strip() != "pass":
            sys.exit(f"expected the line 'pass' on stdin, got {line.strip()!r}")
        times = []
        for bgr, camera in frames:
            t = time.perf_counter()
            detect(bgr, camera, job)
            times.append((time.perf_counter() - t) * 1e3)
        print(json.dumps({"times_ms": times}), flush=True)


if __name__ == "__main__":
    main()
