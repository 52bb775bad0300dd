#!/usr/bin/env python3
"""Times OpenCV's smoothing filters on image files, one thread.

`pipetrack bench filters` runs this in the same run, on the same files, to
put OpenCV's time beside pipetrack's for each filter. Standalone:

    python3 bench/opencv_filters.py --repeat 7 \
        --filters '[{"kind": "median", "ksize": 5}]' IMAGE...

Needs `pip install opencv-python-headless numpy`.

For every file, in order: the file is decoded (cv2.IMREAD_COLOR), turned
gray (cv2.COLOR_BGR2GRAY) and equalised (cv2.equalizeHist): the input the
paper chain's smoothing stage sees. Each filter then runs once untimed and
`--repeat` times timed (time.perf_counter around the call alone); the
file's time for it is the median of those runs, in milliseconds.

Filters, as `pipetrack_vision::kernels::smooth::SmoothFilter` serialises
them (`kind` plus its sizes):

    gaussian  {ksize}                        cv2.GaussianBlur(img, (k, k), 0)
    box       {ksize}                        cv2.blur(img, (k, k))
    median    {ksize}                        cv2.medianBlur(img, k)
    bilateral {d, sigma_color, sigma_space}  cv2.bilateralFilter(img, d, sc, ss)

OpenCV runs with its defaults otherwise (its Intel IPP paths enabled, as a
user of the wheel gets them) and `cv2.setNumThreads(1)`.

Output: one JSON line per file, {"file", "width", "height", "ms": [one
median per filter, in the order given], "opencv": version}; a file that
cannot be read gives {"file", "error"}.
"""

import argparse
import json
import statistics
import sys
import time

import cv2


def call(f, img):
    kind = f["kind"]
    if kind == "gaussian":
        k = int(f["ksize"])
        return lambda: cv2.GaussianBlur(img, (k, k), 0)
    if kind == "box":
        k = int(f["ksize"])
        return lambda: cv2.blur(img, (k, k))
    if kind == "median":
        k = int(f["ksize"])
        return lambda: cv2.medianBlur(img, k)
    if kind == "bilateral":
        d, sc, ss = int(f["d"]), float(f["sigma_color"]), float(f["sigma_space"])
        return lambda: cv2.bilateralFilter(img, d, sc, ss)
    raise ValueError(f"unknown filter kind {kind!r}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--filters", required=True, help="JSON list of filters")
    ap.add_argument("files", nargs="+")
    args = ap.parse_args()
    cv2.setNumThreads(args.threads)
    filters = json.loads(args.filters)
    for path in args.files:
        img = cv2.imread(path, cv2.IMREAD_COLOR)
        if img is None:
            print(json.dumps({"file": path, "error": "cannot read"}), flush=True)
            continue
        eq = cv2.equalizeHist(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))
        ms = []
        for f in filters:
            run = call(f, eq)
            run()
            times = []
            for _ in range(max(1, args.repeat)):
                t0 = time.perf_counter()
                run()
                times.append((time.perf_counter() - t0) * 1e3)
            ms.append(statistics.median(times))
        print(json.dumps({"file": path, "width": eq.shape[1], "height": eq.shape[0], "ms": ms,
                          "opencv": cv2.__version__}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
