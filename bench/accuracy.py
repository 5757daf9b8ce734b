#!/usr/bin/env python3
"""Accuracy of fringe on the virtual scanner, against the noise law of DESIGN §4.

For every scene x pattern set x noise level: `fringe simulate`, `fringe reconstruct`,
`fringe evaluate` (exactly what a user runs), then one Markdown row with RMS, the
predicted noise-law bound and their ratio, gross outliers, completeness, sphere size error
P_S, sphere spacing error and flatness, plus the reconstruction time.

--physics prints instead, per cell, what the noise law allows (needs numpy and OpenCV's
Python module): from the ground truth's modulation B and the exact triangulation derivative,
each lit pixel's predicted along-ray noise σ_r, and from it, with correct fringe orders and
Gaussian errors, the fewest gross outliers any reconstruction can expect at 99 % completeness
(the 99 % of lit pixels with the smallest σ_r, each off by > 1 mm with probability
erfc(1/(√2·σ_r/mm))), against the 1e-5 allowed; the largest completeness whose expected gross
fraction stays within 1e-5; and B and σ_r of the pixels the reconstruction left out and of its
gross outliers.

Usage: accuracy.py BUILD_DIR [--camera-width W] [--scenes a,b] [--noise 0.5,1,2]
                   [--patterns 4,12,3] [--reconstruct-args "..."] [--physics]
"""
import argparse
import json
import math
import pathlib
import shlex
import subprocess
import sys
import tempfile

PATTERN_SETS = {
    "4-step x {1,8,64}": ["--periods", "1,8,64", "--steps", "4"],
    "12-step x 32 + CGC": ["--periods", "32", "--steps", "12", "--gray", "complementary"],
    "3-step x {16,1}": ["--periods", "16,1", "--steps", "3"],
}
# Short names (--patterns) and, per set, the finest frequency and its steps (the noise law).
PATTERN_KEYS = {"4": "4-step x {1,8,64}", "12": "12-step x 32 + CGC", "3": "3-step x {16,1}"}
FINEST = {"4-step x {1,8,64}": (64, 4), "12-step x 32 + CGC": (32, 12),
          "3-step x {16,1}": (16, 3)}
GROSS_MM = 1.0         # the gross-outlier distance of `fringe evaluate` (its default)
MAX_GROSS = 1e-5       # DESIGN §4: gross outliers <= 1e-5 of the points
MIN_COMPLETENESS = 0.99  # DESIGN §4: completeness >= 99 % of the lit, visible pixels


def run(cmd):
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{result.stderr}")
    return result.stdout


def fmt(value, scale=1.0, digits=2):
    if value is None:
        return "–"
    return f"{value * scale:.{digits}f}"


def read_map(path):
    """A float TIFF or PNG map as numpy, channels in the file's order."""
    import cv2
    m = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if m is None:
        sys.exit(f"cannot read {path}")
    return m[..., ::-1].copy() if m.ndim == 3 else m  # OpenCV hands colour maps over as BGR


def physics(scan, xyz_path, name):
    """The noise-law figures of one cell (see the module comment)."""
    import cv2
    import numpy as np
    truth = json.loads((scan / "truth" / "truth.json").read_text())
    calib = json.loads((scan / "calibration.json").read_text())
    txyz = read_map(scan / "truth" / "xyz.tiff").astype(np.float64)
    b = read_map(scan / "truth" / "modulation.tiff").astype(np.float64)
    lit = (read_map(scan / "truth" / "mask.png") > 0) & np.isfinite(txyz).all(2)
    xyz = read_map(xyz_path).astype(np.float64)
    periods, steps = FINEST[name]
    # σ_r = |dr/du|·(W_p/periods)·sqrt(2/N)·σ_I/(2π·B), dr/du along the camera ray by a
    # central difference of the projector column (pinhole + distortion, as calibrated).
    proj = calib["projector"]
    rvec, _ = cv2.Rodrigues(np.array(calib["R"], float))
    tvec = np.array(calib["T"], float)
    kp, dp = np.array(proj["K"], float), np.array(proj["dist"], float)
    p = txyz[lit]
    ray = p / np.linalg.norm(p, axis=1)[:, None]
    h = 0.01  # mm
    u1, _ = cv2.projectPoints((p + h * ray).reshape(-1, 1, 3), rvec, tvec, kp, dp)
    u0, _ = cv2.projectPoints((p - h * ray).reshape(-1, 1, 3), rvec, tvec, kp, dp)
    du_dr = (u1[:, 0, 0] - u0[:, 0, 0]) / (2 * h)
    k = proj["width"] / periods / (2 * math.pi) * math.sqrt(2.0 / steps) * truth["noise_sigma_dn"]
    with np.errstate(divide="ignore", invalid="ignore"):
        sigma = np.where(b[lit] > 0, k / (np.abs(du_dr) * b[lit]), np.inf)
    tail = np.frompyfunc(lambda s: math.erfc(GROSS_MM / (math.sqrt(2.0) * s)), 1, 1)
    p_gross = tail(sigma).astype(np.float64)  # per lit pixel, P(|e| > 1 mm)
    done = np.isfinite(xyz[lit]).all(1)
    err = np.linalg.norm(xyz[lit], axis=1) - np.linalg.norm(p, axis=1)
    gross = done & (np.abs(err) > GROSS_MM)
    order = np.argsort(sigma, kind="stable")
    n = lit.sum()
    keep = int(math.ceil(MIN_COMPLETENESS * n))
    cumulative = np.cumsum(p_gross[order])
    within = np.nonzero(cumulative <= MAX_GROSS * np.arange(1, n + 1))[0]
    missing = ~done

    def pct(values, q):
        return f"{np.percentile(values, q):.2f}" if values.size else "–"

    return {
        "lit": int(n), "completeness": done.mean(), "gross": int(gross.sum()),
        "expected_gross": p_gross[done].sum(),
        "min_gross_99": cumulative[keep - 1], "allowed_99": MAX_GROSS * keep,
        "max_completeness": (within.max() + 1) / n if within.size else 0.0,
        "sigma_99": sigma[order[keep - 1]],
        "missing_b": pct(b[lit][missing], 50),
        "missing_low_b": (b[lit][missing] < 3.0).mean() if missing.any() else 0.0,
        "missing_sigma": pct(sigma[missing], 50), "gross_sigma": pct(sigma[gross], 50),
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=pathlib.Path)
    parser.add_argument("--camera-width", type=int, default=0)
    parser.add_argument("--scenes", default="sphere,plane,ball-bar,demo")
    parser.add_argument("--noise", default="0.5,1,2")
    parser.add_argument("--patterns", default="4,12,3", help="pattern sets: 4, 12, 3")
    parser.add_argument("--reconstruct-args", default="",
                        help="extra `fringe reconstruct` options, e.g. \"--max-point-noise 0.2\"")
    parser.add_argument("--physics", action="store_true",
                        help="print what the noise law allows per cell instead")
    args = parser.parse_args()
    fringe = str(args.build / "apps" / "cli" / "fringe")
    sets = [PATTERN_KEYS[key] for key in args.patterns.split(",")]
    if args.physics:
        print("| scene | patterns | σ DN | lit px | completeness % | gross | expected gross | "
              "σ_r at 99 % mm | min. expected gross at 99 % | allowed at 99 % | "
              "max. completeness % at 1e-5 | missing: median B DN | missing: B < 3 DN | "
              "missing: median σ_r mm | gross: median σ_r mm |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    else:
        print("| scene | patterns | σ DN | RMS µm | bound µm | RMS/bound | gross | "
              "completeness % | P_S µm | spacing µm | F µm | ms |")
        print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    worst = {"ratio": 0.0, "gross": 0.0, "completeness": 1.0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for scene in args.scenes.split(","):
            for name in sets:
                flags = PATTERN_SETS[name]
                for sigma in args.noise.split(","):
                    scan = tmp / "scan"
                    cmd = [fringe, "-q", "simulate", "--scene", scene, "--noise", sigma,
                           "-o", str(scan)] + flags
                    if args.camera_width:
                        cmd += ["--camera-width", str(args.camera_width)]
                    run(cmd)
                    run([fringe, "-q", "reconstruct", str(scan / "scan.json"), "-o",
                         str(tmp / "cloud.ply"), "--xyz-map", str(tmp / "xyz.tiff"),
                         "--report", str(tmp / "rec.json")] + shlex.split(args.reconstruct_args))
                    run([fringe, "-q", "evaluate", str(tmp / "xyz.tiff"), "--truth",
                         str(scan / "truth"), "--report", str(tmp / "eval.json")])
                    if args.physics:
                        f = physics(scan, tmp / "xyz.tiff", name)
                        worst["ratio"] = max(worst["ratio"], f["min_gross_99"] / f["allowed_99"])
                        print(f"| {scene} | {name} | {sigma} | {f['lit']} | "
                              f"{100 * f['completeness']:.2f} | {f['gross']} | "
                              f"{f['expected_gross']:.2g} | {f['sigma_99']:.3f} | "
                              f"{f['min_gross_99']:.2g} | {f['allowed_99']:.2g} | "
                              f"{100 * f['max_completeness']:.2f} | {f['missing_b']} | "
                              f"{100 * f['missing_low_b']:.0f} % | {f['missing_sigma']} | "
                              f"{f['gross_sigma']} |", flush=True)
                        continue
                    rec = json.loads((tmp / "rec.json").read_text())
                    ev = json.loads((tmp / "eval.json").read_text())
                    spheres = [o for o in ev["objects"] if o["kind"] == "sphere"]
                    planes = [o for o in ev["objects"] if o["kind"] == "plane"]
                    ps = max((abs(o["size_error_mm"]) for o in spheres
                              if o.get("size_error_mm") is not None), default=None)
                    spacing = max((abs(e["error_mm"]) for e in ev.get("sphere_spacing_errors", [])
                                   if e.get("error_mm") is not None), default=None)
                    flat = max((o["flatness_mm"] for o in planes
                                if o.get("flatness_mm") is not None), default=None)
                    ratio = ev.get("rms_over_predicted")
                    worst["ratio"] = max(worst["ratio"], ratio or 0.0)
                    worst["gross"] = max(worst["gross"], ev["gross_outlier_fraction"])
                    worst["completeness"] = min(worst["completeness"], ev["completeness"])
                    print(f"| {scene} | {name} | {sigma} | {fmt(ev['rms_mm'], 1e3)} | "
                          f"{fmt(ev.get('predicted_rms_mm'), 1e3)} | {fmt(ratio, 1, 3)} | "
                          f"{ev['gross_outliers']} | {fmt(ev['completeness'], 100, 2)} | "
                          f"{fmt(ps, 1e3)} | {fmt(spacing, 1e3)} | {fmt(flat, 1e3)} | "
                          f"{rec['times']['total_ms']:.1f} |", flush=True)
    print()
    if args.physics:
        print(f"worst (min. expected gross at 99 %) / allowed: {worst['ratio']:.3g}")
        return
    print(f"worst RMS/bound {worst['ratio']:.3f}, worst gross-outlier fraction "
          f"{worst['gross']:.2e}, worst completeness {100 * worst['completeness']:.2f} %")


if __name__ == "__main__":
    main()
