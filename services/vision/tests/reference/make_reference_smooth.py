#!/usr/bin/env python3
"""Makes the reference data for `tests/kernels_smooth.rs`.

Run once from anywhere (needs `pip install opencv-python-headless numpy`;
the committed data was made with OpenCV 5.1.0):

    python3 services/vision/tests/reference/make_reference_smooth.py

It writes, under `tests/reference/smooth/`:

* `<case>_gray.png`: each 8-bit gray input (photos from `data/real/` are
  decoded by OpenCV, shrunk and converted here, because JPEG decoders
  differ; saved losslessly so Rust and Python read identical pixels);
* one PNG per (kernel, parameters) output of the OpenCV call written next
  to it in `manifest.json`;
* `manifest.json`: the checks. Each names the kernel, input, parameters,
  expected output file (or value) and the exact call that produced it.

Kernels and calls:

* `box_blur`: `cv2.blur(gray, (k, k))`, k = 3, 5, 7, 15, 17, 21;
* `median_blur`: `cv2.medianBlur(gray, k)`, k = 3, 5, 7;
* `bilateral_filter`: `cv2.bilateralFilter(gray, d, sc, ss)` with
  `cv2.ipp.setUseIPP(False)` (OpenCV's own code) for several (d, sc, ss);
  for d >= 6 the default (IPP enabled) call gives the same image (asserted
  here). For d <= 5 the default call runs Intel IPP, whose output is saved
  too (`expected_ipp`) so the test can state how far it is;
* `max_entropy_threshold`: OpenCV has none. `expected` is this file's model
  of Kapur's rule with the arithmetic documented in `kernels/entropy.rs`
  (math.log, the same summation order), `entropy` the textbook
  H(t) = -sum (p/P0) ln(p/P0) - sum (p/P1) ln(p/P1) for every t (None where
  a class is empty), computed independently from probabilities.

Inputs: three photos shrunk to at most 320x240, one resized to 640x480
(the camera size), and crafted images: noise 37x23, bright noise 41x29
(box sums near 255*k*k), constant 16x12, two-level 20x10, 1x1, 2x3, 5x1,
1x7, gradient 64x48, noise 130x7 (several 64-pixel blocks and a tail).
"""

import json
import math
import pathlib

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "smooth"
REPO = HERE.parents[3]
REAL = REPO / "data" / "real"

cv2.setNumThreads(1)
checks = []


def save(name, img):
    path = OUT / name
    assert cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]), path
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back.shape == img.shape and np.array_equal(back, img), path
    return name


def check(kernel, case, input_file, params, expected, opencv_call, **extra):
    c = {"kernel": kernel, "case": case, "input": input_file, "params": params,
         "expected": expected, "opencv": opencv_call}
    c.update(extra)
    checks.append(c)


def photo_gray(file, size=None, half=False):
    img = cv2.imread(str(REAL / file), cv2.IMREAD_COLOR)
    assert img is not None, file
    if half:
        h, w = img.shape[:2]
        img = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    if size is not None:
        img = cv2.resize(img, size, interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY))


def crafted():
    rng = np.random.default_rng(20240917)
    out = {}
    out["noise37x23"] = rng.integers(0, 256, (23, 37), dtype=np.uint8)
    out["bright41x29"] = rng.integers(225, 256, (29, 41), dtype=np.uint8)
    out["constant16x12"] = np.full((12, 16), 77, np.uint8)
    two = np.full((10, 20), 40, np.uint8)
    two[2:8, 5:15] = 200
    out["twolevel20x10"] = two
    out["tiny1x1"] = rng.integers(0, 256, (1, 1), dtype=np.uint8)
    out["tiny2x3"] = rng.integers(0, 256, (3, 2), dtype=np.uint8)
    out["tiny5x1"] = rng.integers(0, 256, (1, 5), dtype=np.uint8)
    out["tiny1x7"] = rng.integers(0, 256, (7, 1), dtype=np.uint8)
    yy, xx = np.mgrid[0:48, 0:64]
    out["gradient64x48"] = np.clip(xx * 3 + yy * 2, 0, 255).astype(np.uint8)
    out["noise130x7"] = rng.integers(0, 256, (7, 130), dtype=np.uint8)
    return out


def kapur_model(hist):
    """The arithmetic of kernels/entropy.rs, step for step."""
    def hlnh(h):
        return h * math.log(h) if h > 0 else 0.0
    above = [0.0] * 257
    for i in range(255, -1, -1):
        above[i] = above[i + 1] + hlnh(hist[i])
    total = sum(hist)
    n0, a0 = 0, 0.0
    best, best_t = -math.inf, None
    for t in range(255):
        n0 += hist[t]
        a0 += hlnh(hist[t])
        n1 = total - n0
        if n0 == 0 or n1 == 0:
            continue
        h = (math.log(n0) - a0 / n0) + (math.log(n1) - above[t + 1] / n1)
        if h > best:
            best, best_t = h, t
    return 0 if best_t is None else best_t


def kapur_textbook(hist):
    """H(t) from normalised class distributions, for every t (None: a class is empty)."""
    n = float(sum(hist))
    p = [h / n for h in hist] if n else [0.0] * 256
    out = []
    for t in range(255):
        p0 = sum(p[: t + 1])
        p1 = sum(p[t + 1:])
        if p0 <= 0 or p1 <= 0:
            out.append(None)
            continue
        h0 = -sum((q / p0) * math.log(q / p0) for q in p[: t + 1] if q > 0)
        h1 = -sum((q / p1) * math.log(q / p1) for q in p[t + 1:] if q > 0)
        out.append(h0 + h1)
    return out


def entropy_check(case, input_file, img, what):
    hist = np.bincount(img.ravel(), minlength=256).astype(int).tolist()
    check("max_entropy_threshold", case, input_file, {}, kapur_model(hist),
          f"no OpenCV call: Kapur's maximum entropy of {what} (Python model)",
          entropy=kapur_textbook(hist))


BILATERAL = [(5, 50.0, 50.0), (3, 20.0, 5.0), (9, 75.0, 75.0), (0, 30.0, 2.0), (7, 10.0, 1.5)]


def suite(case, gray, big=False):
    f = save(f"{case}_gray.png", gray)
    box_sizes = [5] if big else [3, 5, 7, 15, 17, 21]
    for k in box_sizes:
        check("box_blur", case, f, {"ksize": k}, save(f"{case}_box{k}.png", cv2.blur(gray, (k, k))),
              f"cv2.blur(gray, ({k}, {k}))")
    for k in ([3, 5] if big else [3, 5, 7]):
        check("median_blur", case, f, {"ksize": k}, save(f"{case}_median{k}.png", cv2.medianBlur(gray, k)),
              f"cv2.medianBlur(gray, {k})")
    for (d, sc, ss) in (BILATERAL[:1] if big else BILATERAL):
        call = f"cv2.bilateralFilter(gray, {d}, {sc}, {ss})"
        cv2.ipp.setUseIPP(False)
        own = cv2.bilateralFilter(gray, d, sc, ss)
        cv2.ipp.setUseIPP(True)
        default = cv2.bilateralFilter(gray, d, sc, ss)
        tag = f"bilateral_d{d}_{sc:g}_{ss:g}".replace(".", "p")
        extra = {}
        if np.array_equal(own, default):
            extra["ipp_same"] = True
        else:
            radius = d // 2 if d > 0 else max(1, round(ss * 1.5))
            assert radius <= 2, (case, d, "IPP differs for a radius above 2")
            extra["ipp_same"] = False
            extra["expected_ipp"] = save(f"{case}_{tag}_ipp.png", default)
        check("bilateral_filter", case, f, {"d": d, "sigma_color": sc, "sigma_space": ss},
              save(f"{case}_{tag}.png", own), "cv2.ipp.setUseIPP(False); " + call, **extra)
    entropy_check(case, f, gray, "the gray image")
    eq = cv2.GaussianBlur(cv2.equalizeHist(gray), (5, 5), 0)
    f_eq = save(f"{case}_equalize_gauss5.png", eq)
    entropy_check(case, f_eq, eq, "cv2.GaussianBlur(cv2.equalizeHist(gray), (5, 5), 0)")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*"):
        old.unlink()
    suite("video221840_320x169", photo_gray("arash_video_221840.jpg", half=True))
    suite("poollanes_305x178", photo_gray("bwsi_pool_lanes_5.jpg", half=True))
    suite("pushpak00_320x162", photo_gray("pushpak_pool_frame00.jpg", half=True))
    suite("diver_640x480", photo_gray("arash_web_enbridge_diver.jpg", size=(640, 480)), big=True)
    for case, img in crafted().items():
        suite(case, img)
    # Histograms with exact entropy ties and near-ties.
    for i, levels in enumerate([[10, 20], [0, 255], [5, 6, 7, 8], [100, 100, 101, 150, 151, 152]]):
        img = np.array(levels, np.uint8)[None, :]
        case = f"entropytie{i}"
        entropy_check(case, save(f"{case}_gray.png", img), img, "the gray image")
    manifest = {
        "opencv_version": cv2.__version__,
        "generator": "services/vision/tests/reference/make_reference_smooth.py",
        "notes": "PNG files are 8-bit gray.",
        "checks": checks,
    }
    body = ",\n  ".join(json.dumps(c) for c in checks)
    head = json.dumps({k: v for k, v in manifest.items() if k != "checks"})[:-1]
    (OUT / "manifest.json").write_text(f'{head}, "checks": [\n  {body}\n]}}\n')
    assert json.loads((OUT / "manifest.json").read_text()) == manifest
    total = sum(p.stat().st_size for p in OUT.glob("*"))
    print(f"{len(checks)} checks, {len(list(OUT.glob('*')))} files, {total / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
