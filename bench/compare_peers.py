#!/usr/bin/env python3
"""End-to-end speed of fringe against a numpy implementation of the same steps, in one run.

Steps timed (decoded images already in memory -> point map), 1280x1024, 12 images
(4-step x {1, 8, 64} periods): phase of each frequency (least squares), noise from the fit
residuals, hierarchical unwrapping, the unwrapping-confidence test, the fringe-order check,
triangulation with the projector distortion solved (see numpy_reconstruct). The numpy
version gets the same per-calibration precomputation (camera rays, R·ray) and skips two
things fringe does (saturation re-fits, fringe-order growth); it runs on one core, as numpy's
element-wise operations do. fringe uses every core.

Usage: compare_peers.py BUILD_DIR [--repetitions N] [--baseline OTHER_BUILD_DIR]
Prints a Markdown table; the ratio is numpy median / fringe median, measured in this run.
--baseline also times another build of fringe (e.g. the previous commit's) on the same scan,
alternating the two builds over --rounds rounds, and prints the ratio of their medians.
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


def numpy_reconstruct(images, groups, calib, rays, rrays, min_modulation=3.0, confidence=2.0):
    """The per-frame steps of `fringe reconstruct` for a hierarchical scan, vectorised numpy.

    groups: list of (periods, [image indices], [shifts]) coarse to fine. Steps: least-squares
    phase and modulation per frequency; sensor noise from the fit residuals (every 16th row
    and column); hierarchical unwrapping; the unwrapping-confidence test (noise law); the
    fringe-order check against the 8 neighbour extrapolations; triangulation with the
    projector's lens distortion solved by Newton steps along each pixel's epipolar line.
    (Not included: saturation re-fits and fringe-order growth, which fringe also runs.)
    """
    absolute = None
    prev_periods = None
    valid = None
    mods = []
    residual_var, residual_n = 0.0, 0
    for periods, indices, shifts in groups:
        n = len(indices)
        c = np.cos(np.array(shifts, np.float32))
        d = -np.sin(np.array(shifts, np.float32))
        design = np.stack([np.ones(n, np.float32), c, d], axis=1)
        pinv = np.linalg.pinv(design).astype(np.float32)  # 3 x n
        acc = [np.zeros(images[0].shape, np.float32) for _ in range(3)]
        for k, i in enumerate(indices):
            for r in range(3):
                acc[r] += pinv[r, k] * images[i]
        offset, a, b = acc
        wrapped = np.arctan2(b, a)
        modulation = np.sqrt(a * a + b * b)
        mods.append((periods, n, modulation))
        ok = modulation > min_modulation
        valid = ok if valid is None else (valid & ok)
        if n >= 4:  # residuals on a 16 x 16 grid
            sl = (slice(None, None, 16), slice(None, None, 16))
            fit_ok = ok[sl] & (modulation[sl] > 4 * min_modulation)
            ssr = np.zeros(fit_ok.shape, np.float64)
            for k, i in enumerate(indices):
                model = offset[sl] + a[sl] * c[k] + b[sl] * d[k]
                ssr += (images[i][sl] - model) ** 2
            residual_var += ssr[fit_ok].sum() / (n - 3)
            residual_n += int(fit_ok.sum())
        if absolute is None:
            cut = np.pi * (1 + periods)
            absolute = wrapped - 2 * np.pi * np.floor((wrapped - (cut - 2 * np.pi)) / (2 * np.pi))
        else:
            k = np.round((absolute * (periods / prev_periods) - wrapped) / (2 * np.pi))
            absolute = wrapped + 2 * np.pi * k
        prev_periods = periods
    sigma = np.sqrt(residual_var / max(residual_n, 1))
    # Confidence: s^2 = R^2 (2/Nc) s_I^2/Bc^2 + (2/Nf) s_I^2/Bf^2 must stay below the limit.
    limit = (np.pi / (np.sqrt(2) * confidence)) ** 2 / sigma ** 2
    worst = np.zeros(images[0].shape, np.float32)
    for (pc, nc, bc), (pf, nf, bf) in zip(mods[:-1], mods[1:]):
        step = (pf / pc) ** 2 * (2 / nc) / (bc * bc) + (2 / nf) / (bf * bf)
        worst = np.maximum(worst, step)
    valid &= worst <= limit
    absolute[~valid] = np.nan
    # Fringe-order check: some direction's linear extrapolation must agree within 1.5 rad.
    padded = np.pad(absolute, 2, constant_values=np.nan)
    h, w = absolute.shape
    best = np.full(absolute.shape, np.inf, np.float32)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            if dy == 0 and dx == 0:
                continue
            r1 = padded[2 + dy:2 + dy + h, 2 + dx:2 + dx + w]
            r2 = padded[2 + 2 * dy:2 + 2 * dy + h, 2 + 2 * dx:2 + 2 * dx + w]
            best = np.fmin(best, np.abs(absolute - (2 * r1 - r2)))
    valid &= best < 1.5
    # Triangulation: the projector column u of the point z*ray is fx*xd(t, o) + skew*yd + cx,
    # with (t, o) the undistorted normalized projector point on the epipolar line and xd, yd
    # its Brown distortion; solve u(t) = measured u by Newton from the undistorted guess.
    proj = calib["projector"]
    K = np.array(proj["K"], np.float64)
    dist = list(proj["dist"]) + [0.0] * 5
    k1, k2, p1, p2, k3 = [np.float32(v) for v in dist[:5]]
    fx, skew, cx = np.float32(K[0, 0]), np.float32(K[0, 1]), np.float32(K[0, 2])
    T = np.array(calib["T"], np.float32)
    u = absolute * np.float32(proj["width"] / (2 * np.pi * prev_periods))
    ac, ao, az = rrays[..., 0], rrays[..., 1], rrays[..., 2]
    # Epipolar line o = alpha + beta t (points z*a + T projected).
    lc = T[1] * az - T[2] * ao
    lo = T[2] * ac - T[0] * az
    l2 = T[0] * ao - T[1] * ac
    alpha, beta = -l2 / lo, -lc / lo
    t = (u - cx) / fx
    for _ in range(2):
        o = alpha + beta * t
        r2 = t * t + o * o
        g = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        gp = k1 + r2 * (2 * k2 + 3 * k3 * r2)
        dr2 = 2 * (t + o * beta)
        xd = t * g + 2 * p1 * t * o + p2 * (r2 + 2 * t * t)
        yd = o * g + p1 * (r2 + 2 * o * o) + 2 * p2 * t * o
        dxd = g + t * gp * dr2 + 2 * p1 * (o + t * beta) + p2 * (dr2 + 4 * t)
        dyd = beta * g + o * gp * dr2 + p1 * (dr2 + 4 * o * beta) + 2 * p2 * (o + t * beta)
        t = t - (fx * xd + skew * yd + cx - u) / (fx * dxd + skew * dyd)
    z = (T[0] - t * T[2]) / (t * az - ac)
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
    parser.add_argument("--baseline", type=pathlib.Path,
                        help="another build folder to A/B against (same scan, same run)")
    parser.add_argument("--rounds", type=int, default=4,
                        help="with --baseline: alternations of the two builds")
    args = parser.parse_args()
    fringe = args.build / "apps" / "cli" / "fringe"
    with tempfile.TemporaryDirectory() as tmp:
        scan_dir = pathlib.Path(tmp) / "scan"
        subprocess.run([str(fringe), "-q", "simulate", "--scene", "demo", "--periods", "1,8,64",
                        "--steps", "4", "--noise", "1", "-o", str(scan_dir)], check=True,
                       capture_output=True)
        if args.baseline is not None:
            new_runs, base_runs = [], []
            for _ in range(args.rounds):
                base_runs.append(time_fringe(args.baseline, scan_dir, args.repetitions)[0])
                new_runs.append(time_fringe(args.build, scan_dir, args.repetitions)[0])
        ours, our_points = time_fringe(args.build, scan_dir, args.repetitions)
        theirs, their_points = time_numpy(scan_dir, args.repetitions)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"numpy {np.__version__}, OpenCV {cv2.__version__}")
    print()
    print("| implementation | median ms | points | ratio |")
    print("|---|---:|---:|---:|")
    print(f"| fringe (all cores) | {ours:.2f} | {our_points} | 1.0 |")
    print(f"| numpy (1 core, same steps) | {theirs:.2f} | {their_points} | "
          f"{theirs / ours:.1f}x slower |")
    if args.baseline is not None:
        base, new = statistics.median(base_runs), statistics.median(new_runs)
        print()
        print(f"A/B over {args.rounds} alternating rounds of {args.repetitions} repetitions "
              "(median of the rounds' medians):")
        print()
        print("| build | median ms | rounds' medians (ms) |")
        print("|---|---:|---|")
        print(f"| baseline {args.baseline} | {base:.2f} | "
              f"{', '.join(f'{t:.1f}' for t in base_runs)} |")
        print(f"| {args.build} | {new:.2f} | {', '.join(f'{t:.1f}' for t in new_runs)} |")
        print(f"| ratio new / baseline | {new / base:.3f} | |")


if __name__ == "__main__":
    main()
