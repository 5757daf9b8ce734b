#!/usr/bin/env python3
"""End-to-end speed of fringe against a numpy implementation of the same steps, in one run.

Steps timed (decoded images already in memory -> point map), 1280x1024, 12 images
(4-step x {1, 8, 64} periods):
  phase of each frequency (least squares), hierarchical unwrapping, triangulation.
The numpy version gets the same per-calibration precomputation (camera rays, R·ray) and
ignores the projector's lens distortion (less work than fringe, which solves it exactly);
it runs on one core, as numpy's element-wise operations do. fringe uses every core.

Usage: compare_peers.py BUILD_DIR [--repetitions N]
Prints a Markdown table; the ratio is numpy median / fringe median, measured in this run.
"""
import argparse
import json
import os
import pathlib
import platform
import statistics
import subprocess
import tempfile
import time

import cv2
import numpy as np


def numpy_reconstruct(images, groups, calib, rays, rrays, min_modulation=3.0):
    """groups: list of (periods, [image indices], [shifts]) coarse to fine."""
    absolute = None
    prev_periods = None
    valid = None
    for periods, indices, shifts in groups:
        s = np.zeros(images[0].shape, np.float32)
        c = np.zeros(images[0].shape, np.float32)
        for i, shift in zip(indices, shifts):
            s += images[i] * np.float32(np.sin(shift))
            c += images[i] * np.float32(np.cos(shift))
        n = len(indices)
        wrapped = np.arctan2(-s, c)
        modulation = (2.0 / n) * np.sqrt(s * s + c * c)
        ok = modulation > min_modulation
        valid = ok if valid is None else (valid & ok)
        if absolute is None:
            absolute = np.mod(wrapped, 2 * np.pi)
        else:
            k = np.round((absolute * (periods / prev_periods) - wrapped) / (2 * np.pi))
            absolute = wrapped + 2 * np.pi * k
        prev_periods = periods
    proj = calib["projector"]
    fx, cx = proj["K"][0][0], proj["K"][0][2]
    tx, tz = calib["T"][0], calib["T"][2]
    u = absolute * np.float32(proj["width"] / (2 * np.pi * prev_periods))
    xn = (u - np.float32(cx)) / np.float32(fx)
    z = (np.float32(tx) - xn * np.float32(tz)) / (xn * rrays[..., 2] - rrays[..., 0])
    xyz = rays * z[..., None]
    xyz[~valid] = np.nan
    return xyz


def time_numpy(scan_dir, repetitions):
    manifest = json.loads((scan_dir / "scan.json").read_text())
    calib = json.loads((scan_dir / manifest["calibration"]).read_text())
    images = [cv2.imread(str(scan_dir / im["file"]), cv2.IMREAD_UNCHANGED).astype(np.float32)
              for im in manifest["images"]]
    groups = {}
    for i, im in enumerate(manifest["images"]):
        p = im["pattern"]
        if p["kind"] == "sinusoid":
            groups.setdefault(p["periods"], ([], []))
            groups[p["periods"]][0].append(i)
            groups[p["periods"]][1].append(p["shift"])
    groups = [(p, *groups[p]) for p in sorted(groups)]
    cam = calib["camera"]
    h, w = cam["height"], cam["width"]
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pixels = np.stack([xs.ravel(), ys.ravel()], axis=1).reshape(-1, 1, 2)
    normalized = cv2.undistortPoints(pixels, np.array(cam["K"]), np.array(cam["dist"]))
    rays = np.concatenate([normalized.reshape(h, w, 2), np.ones((h, w, 1))], axis=2)
    rrays = rays @ np.array(calib["R"]).T
    rays, rrays = rays.astype(np.float32), rrays.astype(np.float32)
    numpy_reconstruct(images, groups, calib, rays, rrays)  # warm-up
    times = []
    for _ in range(repetitions):
        t = time.perf_counter()
        xyz = numpy_reconstruct(images, groups, calib, rays, rrays)
        times.append((time.perf_counter() - t) * 1e3)
    points = int(np.isfinite(xyz[..., 2]).sum())
    return statistics.median(times), points


def time_fringe(build, scan_dir, repetitions):
    binary = build / "bench" / "pipeline_benchmark"
    env = dict(os.environ, FRINGE_BENCH_SCAN=str(scan_dir / "scan.json"))
    out = subprocess.run(
        [str(binary), "--benchmark_filter=BM_Reconstruct_4step_1_8_64/majority_repair:0",
         f"--benchmark_repetitions={repetitions}", "--benchmark_format=json"],
        env=env, check=True, capture_output=True, text=True).stdout
    runs = [b for b in json.loads(out)["benchmarks"] if b.get("run_type") == "iteration"]
    return statistics.median(b["real_time"] for b in runs), int(runs[0]["points"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=pathlib.Path)
    parser.add_argument("--repetitions", type=int, default=15)
    args = parser.parse_args()
    fringe = args.build / "apps" / "cli" / "fringe"
    with tempfile.TemporaryDirectory() as tmp:
        scan_dir = pathlib.Path(tmp) / "scan"
        subprocess.run([str(fringe), "-q", "simulate", "--scene", "demo", "--periods", "1,8,64",
                        "--steps", "4", "--noise", "1", "-o", str(scan_dir)], check=True,
                       capture_output=True)
        ours, our_points = time_fringe(args.build, scan_dir, args.repetitions)
        theirs, their_points = time_numpy(scan_dir, args.repetitions)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"numpy {np.__version__}, OpenCV {cv2.__version__}")
    print()
    print("| implementation | median ms | points | ratio |")
    print("|---|---:|---:|---:|")
    print(f"| fringe (all cores) | {ours:.2f} | {our_points} | 1.0 |")
    print(f"| numpy (1 core, no projector distortion) | {theirs:.2f} | {their_points} | "
          f"{theirs / ours:.1f}x slower |")


if __name__ == "__main__":
    main()
