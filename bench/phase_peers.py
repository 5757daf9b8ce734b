#!/usr/bin/python3
"""Phase retrieval speed, side by side: fringe's methods (Google Benchmark BM_PhaseMethod of
the phase_benchmark binary), OpenCV structured_light SinusoidalPattern (PSP and FTP) and
numpy, on the same kind of input (8-bit fringes A = 120, B = 100, 64 fringes per 1280 px,
sigma 1.5 DN) at 1280x1024 and 4096x3000.

    bench/phase_peers.py --binary build/bench/phase_benchmark [--repetitions 3] [--json out.json]
                         [--fringe-results bm.json]

Prints one table of pixels/s (median of the repetitions; fringe: its min-time repetition as
Google Benchmark reports it) and the ratios against OpenCV's PSP. See docs/phase.md.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import cv2
import numpy as np

SIZES = [(1280, 1024), (4096, 3000)]


def make_frames(width, height, shifts, seed=1, axis_y=False):
    rng = np.random.default_rng(seed)
    x = np.arange(width, dtype=np.float64)[None, :]
    y = np.arange(height, dtype=np.float64)[:, None]
    periods = 64.0 * width / 1280.0
    if axis_y:
        phase = 2 * np.pi * periods * (y + 0.1 * x) / width
    else:
        phase = 2 * np.pi * periods * (x + 0.1 * y) / width
    frames = []
    for s in shifts:
        v = 120.0 + 100.0 * np.cos(phase + s) + rng.normal(0.0, 1.5, phase.shape)
        frames.append(np.clip(np.rint(v), 0, 255).astype(np.uint8))
    return frames, phase


def median_time(fn, repetitions):
    times = []
    for _ in range(repetitions):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def numpy_nstep(frames, shifts):
    """float32 N-step least squares for equal shifts: two weighted sums and arctan2."""
    n = len(frames)
    s = np.zeros(frames[0].shape, np.float32)
    c = np.zeros(frames[0].shape, np.float32)
    for k, f in enumerate(frames):
        fk = f.astype(np.float32)
        s -= np.float32(np.sin(shifts[k])) * fk
        c += np.float32(np.cos(shifts[k])) * fk
    return np.arctan2(s, c)


def opencv_sinusoidal(width, height, method, shift):
    params = cv2.structured_light.SinusoidalPattern.Params()
    params.width = width
    params.height = height
    params.nbrOfPeriods = int(64 * width / 1280)
    params.shiftValue = float(shift)
    params.methodId = method
    params.horizontal = False
    params.setMarkers = False
    return cv2.structured_light.SinusoidalPattern_create(params)


def run_fringe(binary, repetitions, saved=None):
    if saved:
        with open(saved) as f:
            data = json.load(f)
    else:
        out = subprocess.run(
            [binary, "--benchmark_filter=BM_PhaseMethod", "--benchmark_format=json",
             f"--benchmark_repetitions={repetitions}", "--benchmark_report_aggregates_only=true"],
            check=True, capture_output=True, text=True)
        data = json.loads(out.stdout)
    rows = {}
    for b in data["benchmarks"]:
        if b.get("aggregate_name") != "min":
            continue
        size = (int(b["width"]), int(b["height"]))
        seconds = b["real_time"] / 1e3  # ms unit
        rows[(b["label"], size)] = (size[0] * size[1] / seconds, b["rms_error_rad"], seconds)
    return rows, data.get("context", {})


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", default="build/bench/phase_benchmark")
    ap.add_argument("--repetitions", type=int, default=3)
    ap.add_argument("--json", help="write all figures here")
    ap.add_argument("--fringe-results",
                    help="Google Benchmark JSON of an earlier BM_PhaseMethod run (skips running it)")
    args = ap.parse_args()
    if not args.fringe_results and not os.path.exists(args.binary):
        sys.exit(f"{args.binary}: not found (build the phase_benchmark target)")

    fringe_rows, context = run_fringe(args.binary, args.repetitions, args.fringe_results)
    peers = {}
    for width, height in SIZES:
        size = (width, height)
        three = [2 * np.pi * k / 3 for k in range(3)]
        four = [2 * np.pi * k / 4 for k in range(4)]
        f3, truth = make_frames(width, height, three)
        f4, _ = make_frames(width, height, four)
        # numpy (one core: numpy's elementwise ops are single-threaded)
        t = median_time(lambda: numpy_nstep(f3, three), args.repetitions)
        err = np.sqrt(np.mean(np.angle(np.exp(1j * (numpy_nstep(f3, three) - truth))) ** 2))
        peers[("numpy 3-step", size)] = (width * height / t, err, t)
        t = median_time(lambda: numpy_nstep(f4, four), args.repetitions)
        peers[("numpy 4-step", size)] = (width * height / t, float("nan"), t)
        # OpenCV PSP (3-step only, correct only for 2π/3) and FTP (needs 3 images: the shadow
        # mask reads images 0..2; only image 0 feeds the phase)
        cv2.setNumThreads(2)
        psp = opencv_sinusoidal(width, height, cv2.structured_light.PSP, 2 * np.pi / 3)
        # OpenCV's PSP formula expects frames at -δ, 0, +δ around image 0 (PEERS.md).
        order = [f3[0], f3[2], f3[1]]
        reps = max(1, args.repetitions if width <= 1280 else 1)
        t = median_time(lambda: psp.computePhaseMap(order), reps)
        peers[("opencv PSP 3-step", size)] = (width * height / t, float("nan"), t)
        ftp = opencv_sinusoidal(width, height, cv2.structured_light.FTP, 0.0)
        t = median_time(lambda: ftp.computePhaseMap([f3[0], f3[0], f3[0]]), reps)
        peers[("opencv FTP", size)] = (width * height / t, float("nan"), t)

    print(f"machine: {context.get('num_cpus', '?')} CPUs at {context.get('mhz_per_cpu', '?')} MHz"
          f" (fringe: all cores; numpy and OpenCV structured_light are serial)")
    print(f"{'method':28s} {'size':>10s} {'Mpixel/s':>10s} {'ms':>9s} {'rms err rad':>12s} {'vs OpenCV PSP':>14s}")
    all_rows = {**fringe_rows, **peers}
    for width, height in SIZES:
        size = (width, height)
        psp_rate = peers[("opencv PSP 3-step", size)][0]
        for (name, s), (rate, err, seconds) in sorted(all_rows.items(), key=lambda kv: kv[0][0]):
            if s != size:
                continue
            print(f"{name:28s} {width}x{height:<5d} {rate / 1e6:10.1f} {seconds * 1e3:9.2f} "
                  f"{err:12.4g} {rate / psp_rate:13.1f}x")
        print()
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{"method": k[0], "width": k[1][0], "height": k[1][1], "pixels_per_s": v[0],
                        "rms_error_rad": v[1], "seconds": v[2]} for k, v in all_rows.items()],
                      f, indent=1)


if __name__ == "__main__":
    main()
