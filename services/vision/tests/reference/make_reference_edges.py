#!/usr/bin/env python3
"""Make the OpenCV reference data for the edge kernels (tests/kernels_edges.rs).

Run once from anywhere; it writes into tests/reference/edges/ next to this file:

    python3 services/vision/tests/reference/make_reference_edges.py

Needs OpenCV 5.1.0 (`opencv-python-headless`) and numpy. Everything is
deterministic: photos come from data/real/ (JPEG decoded by OpenCV), crafted
inputs from a fixed numpy seed, and the outputs from the OpenCV calls written
into manifest.json next to each file ("call"). The Rust tests read only the
lossless files written here, never the JPEGs.

Files (all little-endian, row-major, no header):
  <input>.png                 8-bit grayscale input
  <input>.sobel_<border>.gx.i16 / .gy.i16
                              cv2.Sobel(img, cv2.CV_16S, 1, 0 / 0, 1, ksize=3,
                              borderType=...) as raw int16
  <input>.canny_<lo>_<hi>_<l1|l2>.png
                              cv2.Canny(img, lo, hi, apertureSize=3, L2gradient=...)
  manifest.json               every case, its parameters and the exact call;
                              Hough segments are stored inline as [x1,y1,x2,y2].
"""
import json
import os
import sys

import cv2
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "edges")
REPO = os.path.abspath(os.path.join(HERE, "..", "..", "..", ".."))
REAL = os.path.join(REPO, "data", "real")

assert cv2.__version__ == "5.1.0", cv2.__version__
cv2.setNumThreads(1)
os.makedirs(OUT, exist_ok=True)

manifest = {
    "opencv_version": cv2.__version__,
    "generator": "services/vision/tests/reference/make_reference_edges.py",
    "inputs": [],
    "sobel": [],
    "canny": [],
    "hough": [],
}


def gray_of(name):
    img = cv2.imread(os.path.join(REAL, name), cv2.IMREAD_COLOR)
    assert img is not None, name
    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)


def chain(gray):
    """The paper chain up to Canny: equalizeHist -> GaussianBlur 5x5 sigma 0 ->
    Otsu -> erode + dilate with a 3x3 ones kernel. Returns (blurred, opened)."""
    eq = cv2.equalizeHist(gray)
    blur = cv2.GaussianBlur(eq, (5, 5), 0)
    _, binary = cv2.threshold(blur, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    k = np.ones((3, 3), np.uint8)
    opened = cv2.dilate(cv2.erode(binary, k), k)
    return blur, opened


def add_input(name, img, kind, origin):
    assert img.dtype == np.uint8 and img.ndim == 2
    img = np.ascontiguousarray(img)
    cv2.imwrite(os.path.join(OUT, name + ".png"), img)
    manifest["inputs"].append({
        "name": name, "png": name + ".png", "width": int(img.shape[1]),
        "height": int(img.shape[0]), "kind": kind, "origin": origin,
    })
    return img


BORDERS = {"replicate": cv2.BORDER_REPLICATE, "reflect101": cv2.BORDER_REFLECT_101}


def add_sobel(name, img, border):
    b = BORDERS[border]
    gx = cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=3, borderType=b)
    gy = cv2.Sobel(img, cv2.CV_16S, 0, 1, ksize=3, borderType=b)
    base = f"{name}.sobel_{border}"
    gx.astype("<i2").tofile(os.path.join(OUT, base + ".gx.i16"))
    gy.astype("<i2").tofile(os.path.join(OUT, base + ".gy.i16"))
    cvb = {"replicate": "cv2.BORDER_REPLICATE", "reflect101": "cv2.BORDER_REFLECT_101"}[border]
    manifest["sobel"].append({
        "input": name, "border": border, "gx": base + ".gx.i16", "gy": base + ".gy.i16",
        "call": f"cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=3, borderType={cvb}) and (0, 1)",
    })


def canny_file(name, lo, hi, l2):
    return f"{name}.canny_{lo:g}_{hi:g}_{'l2' if l2 else 'l1'}.png"


def add_canny(name, img, lo, hi, l2=False):
    edges = cv2.Canny(img, lo, hi, apertureSize=3, L2gradient=l2)
    # The reference must not depend on OpenCV's thread count.
    cv2.setNumThreads(2)
    again = cv2.Canny(img, lo, hi, apertureSize=3, L2gradient=l2)
    cv2.setNumThreads(1)
    assert np.array_equal(edges, again)
    f = canny_file(name, lo, hi, l2)
    cv2.imwrite(os.path.join(OUT, f), edges)
    manifest["canny"].append({
        "input": name, "low": lo, "high": hi, "l2_gradient": l2, "png": f,
        "edge_pixels": int(np.count_nonzero(edges)),
        "call": f"cv2.Canny(img, {lo:g}, {hi:g}, apertureSize=3, L2gradient={l2})",
    })
    return edges


def add_hough(edges_png, edges, rho, theta_num, theta_den, threshold, min_len, max_gap):
    theta = np.pi * theta_num / theta_den
    lines = cv2.HoughLinesP(edges, rho, theta, threshold, minLineLength=min_len, maxLineGap=max_gap)
    segs = [] if lines is None else [[int(v) for v in l] for l in np.asarray(lines).reshape(-1, 4)]
    th = "np.pi" if theta_num == 1 else f"{theta_num}*np.pi"
    manifest["hough"].append({
        "edges": edges_png, "rho": rho, "theta": float(theta),
        "theta_expr": f"{th}/{theta_den}", "threshold": threshold,
        "min_line_length": min_len, "max_line_gap": max_gap,
        "edge_pixels": int(np.count_nonzero(edges)),
        "call": f"cv2.HoughLinesP(edges, {rho:g}, {th}/{theta_den}, {threshold}, "
                f"minLineLength={min_len:g}, maxLineGap={max_gap:g})",
        "segments": segs,
    })


# ---- photos -------------------------------------------------------------
# One 640x480 frame (the camera size; a pool photo with lane lines, 640x360
# stretched to 640x480).
big = cv2.resize(gray_of("bwsi_pool_lanes_rov_pool.jpg"), (640, 480), interpolation=cv2.INTER_LINEAR)
photos = [("rov640", big, "bwsi_pool_lanes_rov_pool.jpg gray, resized to 640x480 (INTER_LINEAR)")]
# Smaller ones: half size (INTER_AREA), or as is when already small.
for stem, fname in [("pipe_video", "arash_video_222025.jpg"),
                    ("pushpak", "pushpak_pool_frame00.jpg"),
                    ("diver", "arash_web_enbridge_diver.jpg")]:
    g = gray_of(fname)
    g = cv2.resize(g, (g.shape[1] // 2, g.shape[0] // 2), interpolation=cv2.INTER_AREA)
    photos.append((stem, g, f"{fname} gray, halved (INTER_AREA)"))
photos.append(("subpipe", gray_of("subpipe_figtile_c0_1693574119.jpg"),
               "subpipe_figtile_c0_1693574119.jpg gray, as is"))

for stem, g, origin in photos:
    blur, opened = chain(g)
    for suffix, img, kind in [("gray", g, "natural"), ("blur", blur, "natural-blurred"),
                              ("open", opened, "binary")]:
        name = f"{stem}_{suffix}"
        kind_origin = origin + ("" if suffix == "gray" else
                                    " -> equalizeHist -> GaussianBlur((5,5), 0)" +
                                    ("" if suffix == "blur" else
                                     " -> threshold(0, 255, BINARY|OTSU) -> erode(ones 3x3) -> dilate(ones 3x3)"))
        add_input(name, img, kind, kind_origin)
        e = add_canny(name, img, 50, 150)
        add_canny(name, img, 50, 150, l2=True)
        add_hough(canny_file(name, 50, 150, False), e, 1, 1, 180, 60, 60, 10)
        if stem == "rov640":
            for lo, hi in [(20, 60), (100, 250), (150, 50), (0, 0), (30.7, 90.2)]:
                dense = add_canny(name, img, lo, hi)
                if (lo, hi) == (20, 60) and suffix != "open":
                    # a denser edge map for the Hough transform
                    add_hough(canny_file(name, lo, hi, False), dense, 1, 1, 180, 60, 60, 10)
            add_canny(name, img, 20, 60, l2=True)
            add_canny(name, img, 30.7, 90.2, l2=True)
            # other Hough parameters on the same edge map
            add_hough(canny_file(name, 50, 150, False), e, 2, 1, 90, 40, 30, 5)
            add_hough(canny_file(name, 50, 150, False), e, 1, 1, 360, 80, 40, 20)
            add_hough(canny_file(name, 50, 150, False), e, 0.5, 1, 180, 30, 20, 3)

# A crop of the big frame for Sobel (kept small: raw int16 files).
crop = big[200:296, 240:368]
add_input("rov_crop", crop, "natural", "rov640_gray[200:296, 240:368]")
for b in BORDERS:
    add_sobel("rov_crop", crop, b)
add_canny("rov_crop", crop, 50, 150)

# ---- crafted ------------------------------------------------------------
rng = np.random.default_rng(20240611)
crafted = {
    "noise": (rng.integers(0, 256, (48, 64), dtype=np.uint8), "uniform noise 64x48, numpy seed 20240611"),
    "row1x17": (rng.integers(0, 256, (1, 17), dtype=np.uint8), "one row of 17 noise pixels"),
    "col17x1": (rng.integers(0, 256, (17, 1), dtype=np.uint8), "one column of 17 noise pixels"),
    "tiny3x3": (np.array([[0, 255, 0], [255, 0, 255], [10, 200, 90]], np.uint8), "3x3 hand-made"),
    "tiny2x2": (np.array([[0, 255], [255, 40]], np.uint8), "2x2 hand-made"),
    "one1x1": (np.array([[77]], np.uint8), "1x1"),
    "wide2x40": (rng.integers(0, 256, (2, 40), dtype=np.uint8), "2 rows of 40 noise pixels"),
}
# Synthetic pipe: two bright parallel stripes (pipe edges) leaning ~20 deg,
# on a noisy dark background, lightly blurred.
h, w = 240, 320
yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
ang = np.deg2rad(20.0)
d = (xx - 160) * np.cos(ang) - (yy - 120) * np.sin(ang)  # signed distance to the axis
img = 40 + rng.normal(0, 6, (h, w))
img[np.abs(d - 30) < 4] = 210
img[np.abs(d + 30) < 4] = 200
img[np.abs(d) < 26] += 25  # the pipe body, a bit brighter
stripes = cv2.GaussianBlur(np.clip(img, 0, 255).astype(np.uint8), (3, 3), 0)
crafted["stripes"] = (stripes, "synthetic pipe: two 8 px bright stripes 60 px apart, 20 deg lean, noise sigma 6, GaussianBlur 3x3")

for name, (img, origin) in crafted.items():
    add_input(name, img, "crafted", origin)
    for b in BORDERS:
        if name != "stripes":
            add_sobel(name, img, b)
    e = add_canny(name, img, 50, 150)
    add_canny(name, img, 50, 150, l2=True)
    if name == "noise":
        add_canny(name, img, 200, 400)
        add_canny(name, img, 300, 900, l2=True)
    if name == "stripes":
        add_hough(canny_file(name, 50, 150, False), e, 1, 1, 180, 60, 60, 10)
        add_hough(canny_file(name, 50, 150, False), e, 1, 1, 180, 30, 30, 5)

with open(os.path.join(OUT, "manifest.json"), "w") as fh:
    json.dump(manifest, fh, indent=1)
    fh.write("\n")

total = sum(os.path.getsize(os.path.join(OUT, f)) for f in os.listdir(OUT))
print(f"wrote {len(os.listdir(OUT))} files, {total / 1e6:.2f} MB into {OUT}", file=sys.stderr)
