#!/usr/bin/env python3
"""Makes the OpenCV reference data for `tests/kernels_basic.rs`.

Run once from anywhere (needs `pip install opencv-python-headless numpy`;
the committed data was made with OpenCV 5.1.0):

    python3 services/vision/tests/reference/make_reference_basic.py

It writes, under `tests/reference/basic/`:

* `<case>_bgr.png`: each input image, 8-bit BGR as OpenCV holds it (saved
  losslessly, so Rust and Python read identical pixels; the photos are first
  decoded from JPEG by OpenCV and shrunk here, because JPEG decoders differ);
* one PNG per (kernel, parameters) output, made by the OpenCV call written
  next to it in `manifest.json`;
* `manifest.json`: the list of checks. Each check names the kernel, its input
  file, its parameters, the expected output file (or value) and the exact
  OpenCV call that produced it.

Inputs: three photos from `data/real/` shrunk to at most 320x240, one photo
resized to 640x480 (the camera size; also the benchmark input), and crafted
images: noise 37x23, a constant image, a two-level image, 1x1, 2x3, 5x1, a
gradient.
"""

import json
import pathlib
from fractions import Fraction

import cv2
import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
OUT = HERE / "basic"
REPO = HERE.parents[3]
REAL = REPO / "data" / "real"

cv2.setNumThreads(1)
K3 = np.ones((3, 3), np.uint8)
checks = []


def save(name, img):
    path = OUT / name
    assert cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9]), path
    # Read back to be sure the file holds exactly these pixels.
    back = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert back.shape == img.shape and np.array_equal(back, img), path
    return name


def check(kernel, case, input_file, params, expected, opencv_call, **extra):
    c = {"kernel": kernel, "case": case, "input": input_file, "params": params,
         "expected": expected, "opencv": opencv_call}
    c.update(extra)
    checks.append(c)


def otsu_check(case, input_file, img, call):
    """An Otsu check: the default (IPP) result, OpenCV's own result, and the
    thresholds that tie exactly for the largest between-class variance."""
    t_ipp, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    cv2.ipp.setUseIPP(False)
    t_own, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    cv2.ipp.setUseIPP(True)
    h = np.bincount(img.ravel(), minlength=256).tolist()
    n, s = sum(h), sum(i * c for i, c in enumerate(h))
    best, ties, n1, s1 = None, [], 0, 0
    for t, c in enumerate(h):
        n1, s1 = n1 + c, s1 + t * c
        if c == 0 or n1 == n:
            continue  # an empty bin repeats the split of the one before it
        v = Fraction((n * s1 - n1 * s) ** 2, n1 * (n - n1))  # ∝ between-class variance
        if best is None or v > best:
            best, ties = v, [t]
        elif v == best:
            ties.append(t)
    check("otsu_threshold", case, input_file, {}, int(t_ipp), call,
          expected_ipp_off=int(t_own), exact_ties=ties if len(ties) > 1 else [],
          opencv_ipp_off="cv2.ipp.setUseIPP(False); " + call)
    return t_ipp


def photo(file, size=None, half=False):
    img = cv2.imread(str(REAL / file), cv2.IMREAD_COLOR)
    assert img is not None, file
    if half:
        h, w = img.shape[:2]
        img = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    if size is not None:
        img = cv2.resize(img, size, interpolation=cv2.INTER_LINEAR)
    return np.ascontiguousarray(img)


def crafted():
    rng = np.random.default_rng(20240611)
    out = {}
    out["noise37x23"] = rng.integers(0, 256, (23, 37, 3), dtype=np.uint8)
    out["constant16x12"] = np.full((12, 16, 3), (90, 77, 64), np.uint8)
    two = np.zeros((10, 20, 3), np.uint8)
    two[:] = (30, 40, 50)
    two[2:8, 5:15] = (200, 180, 170)
    out["twolevel20x10"] = two
    out["tiny1x1"] = rng.integers(0, 256, (1, 1, 3), dtype=np.uint8)
    out["tiny2x3"] = rng.integers(0, 256, (3, 2, 3), dtype=np.uint8)
    out["tiny5x1"] = rng.integers(0, 256, (1, 5, 3), dtype=np.uint8)
    yy, xx = np.mgrid[0:48, 0:64]
    grad = np.stack([xx * 4, yy * 5, (xx + yy) * 2], axis=-1)
    out["gradient64x48"] = np.clip(grad, 0, 255).astype(np.uint8)
    return out


def full_suite(case, bgr, big=False):
    """All kernels on one input; `big` keeps only the chain outputs."""
    f_bgr = save(f"{case}_bgr.png", bgr)
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    f_gray = save(f"{case}_gray.png", gray)
    check("to_gray_bgr", case, f_bgr, {}, f_gray, "cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)")
    if not big:
        # The same bytes read as RGB (first byte weighs like red).
        rgb_gray = cv2.cvtColor(bgr, cv2.COLOR_RGB2GRAY)
        check("to_gray_rgb", case, f_bgr, {}, save(f"{case}_bytes_as_rgb_gray.png", rgb_gray),
              "cv2.cvtColor(bgr, cv2.COLOR_RGB2GRAY)  # the BGR array's bytes read as RGB")

    eq = cv2.equalizeHist(gray)
    f_eq = save(f"{case}_equalize.png", eq)
    check("equalize_hist", case, f_gray, {}, f_eq, "cv2.equalizeHist(gray)")

    blur = cv2.GaussianBlur(eq, (5, 5), 0)
    f_blur = save(f"{case}_equalize_gauss5.png", blur)
    check("gaussian_blur", case, f_eq, {"ksize": 5, "sigma": 0.0}, f_blur, "cv2.GaussianBlur(equalized, (5, 5), 0)")

    t_chain, binary = cv2.threshold(blur, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    f_bin = save(f"{case}_chain_binary.png", binary)
    otsu_check(case, f_blur, blur, "cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0]")
    check("binarize", case, f_blur, {"thresh": int(t_chain)}, f_bin,
          "cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[1]")
    opened = cv2.dilate(cv2.erode(binary, K3), K3)
    check("open3x3", case, f_bin, {}, save(f"{case}_chain_open.png", opened),
          "cv2.dilate(cv2.erode(binary, np.ones((3, 3), np.uint8)), np.ones((3, 3), np.uint8))")
    if big:
        return

    otsu_check(case, f_gray, gray, "cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0]")
    clahe = cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(gray)
    check("clahe", case, f_gray, {"clip_limit": 2.0, "tiles_x": 8, "tiles_y": 8},
          save(f"{case}_clahe.png", clahe), "cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8)).apply(gray)")
    clahe40 = cv2.createCLAHE(clipLimit=40.0, tileGridSize=(4, 3)).apply(gray)
    check("clahe", case, f_gray, {"clip_limit": 40.0, "tiles_x": 4, "tiles_y": 3},
          save(f"{case}_clahe40_4x3.png", clahe40), "cv2.createCLAHE(clipLimit=40.0, tileGridSize=(4, 3)).apply(gray)")
    for k, s, tag in [(3, 0.0, "gauss3"), (5, 0.0, "gauss5"), (7, 1.5, "gauss7s1.5"), (0, 2.0, "gauss0s2")]:
        out = cv2.GaussianBlur(gray, (k, k), s)
        check("gaussian_blur", case, f_gray, {"ksize": k, "sigma": s}, save(f"{case}_{tag}.png", out),
              f"cv2.GaussianBlur(gray, ({k}, {k}), {s})")
    check("erode3x3", case, f_gray, {}, save(f"{case}_erode.png", cv2.erode(gray, K3)),
          "cv2.erode(gray, np.ones((3, 3), np.uint8))")
    check("dilate3x3", case, f_gray, {}, save(f"{case}_dilate.png", cv2.dilate(gray, K3)),
          "cv2.dilate(gray, np.ones((3, 3), np.uint8))")
    check("open3x3", case, f_gray, {}, save(f"{case}_open.png", cv2.dilate(cv2.erode(gray, K3), K3)),
          "cv2.dilate(cv2.erode(gray, np.ones((3, 3), np.uint8)), np.ones((3, 3), np.uint8))")


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*"):
        old.unlink()
    full_suite("video221840_320x169", photo("arash_video_221840.jpg", half=True))
    full_suite("poollanes_305x178", photo("bwsi_pool_lanes_5.jpg", half=True))
    full_suite("pushpak00_320x162", photo("pushpak_pool_frame00.jpg", half=True))
    full_suite("diver_640x480", photo("arash_web_enbridge_diver.jpg", size=(640, 480)), big=True)
    for case, img in crafted().items():
        full_suite(case, img)
    # Histograms where two different splits have exactly the same
    # between-class variance: OpenCV's IPP path and its own code may pick
    # different ones (see kernels_basic.rs).
    ties = [[10, 20, 30], [131, 147, 163], [171, 173, 175], [124, 141, 158, 175, 192],
            [0, 1, 2], [90, 108, 126], [164, 172, 180, 188, 196], [1, 3, 5, 7, 9]]
    for i, levels in enumerate(ties):
        img = np.repeat(np.array(levels, np.uint8), 2)[None, :]
        case = f"otsutie{i}"
        otsu_check(case, save(f"{case}_gray.png", img), img,
                   "cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0]")
    manifest = {
        "opencv_version": cv2.__version__,
        "generator": "services/vision/tests/reference/make_reference_basic.py",
        "notes": "PNG files are 8-bit; *_bgr.png hold BGR images as written by cv2.imwrite (stored as RGB in the file).",
        "checks": checks,
    }
    # One check per line: small, and diffs stay readable.
    body = ",\n  ".join(json.dumps(c) for c in checks)
    head = json.dumps({k: v for k, v in manifest.items() if k != "checks"})[:-1]
    (OUT / "manifest.json").write_text(f'{head}, "checks": [\n  {body}\n]}}\n')
    assert json.loads((OUT / "manifest.json").read_text()) == manifest
    total = sum(p.stat().st_size for p in OUT.glob("*"))
    print(f"{len(checks)} checks, {len(list(OUT.glob('*')))} files, {total / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
