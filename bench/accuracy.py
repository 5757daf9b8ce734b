#!/usr/bin/env python3
"""Accuracy of fringe on the virtual scanner, against the noise law of DESIGN §4.

For every scene x pattern set x noise level: `fringe simulate`, `fringe reconstruct`,
`fringe evaluate` (exactly what a user runs), then one Markdown row with RMS, the
predicted noise-law bound and their ratio, gross outliers, completeness, sphere size error
P_S, sphere spacing error and flatness, plus the reconstruction time.

Usage: accuracy.py BUILD_DIR [--camera-width W] [--scenes a,b] [--noise 0.5,1,2]
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

PATTERN_SETS = {
    "4-step x {1,8,64}": ["--periods", "1,8,64", "--steps", "4"],
    "12-step x 32 + CGC": ["--periods", "32", "--steps", "12", "--gray", "complementary"],
    "3-step x {16,1}": ["--periods", "16,1", "--steps", "3"],
}


def run(cmd):
    result = subprocess.run(cmd, capture_output=True, text=True)
    if result.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{result.stderr}")
    return result.stdout


def fmt(value, scale=1.0, digits=2):
    if value is None:
        return "–"
    return f"{value * scale:.{digits}f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("build", type=pathlib.Path)
    parser.add_argument("--camera-width", type=int, default=0)
    parser.add_argument("--scenes", default="sphere,plane,ball-bar,demo")
    parser.add_argument("--noise", default="0.5,1,2")
    args = parser.parse_args()
    fringe = str(args.build / "apps" / "cli" / "fringe")
    print("| scene | patterns | σ DN | RMS µm | bound µm | RMS/bound | gross | "
          "completeness % | P_S µm | spacing µm | F µm | ms |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    worst = {"ratio": 0.0, "gross": 0.0, "completeness": 1.0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for scene in args.scenes.split(","):
            for name, flags in PATTERN_SETS.items():
                for sigma in args.noise.split(","):
                    scan = tmp / "scan"
                    cmd = [fringe, "-q", "simulate", "--scene", scene, "--noise", sigma,
                           "-o", str(scan)] + flags
                    if args.camera_width:
                        cmd += ["--camera-width", str(args.camera_width)]
                    run(cmd)
                    run([fringe, "-q", "reconstruct", str(scan / "scan.json"), "-o",
                         str(tmp / "cloud.ply"), "--xyz-map", str(tmp / "xyz.tiff"),
                         "--report", str(tmp / "rec.json")])
                    run([fringe, "-q", "evaluate", str(tmp / "xyz.tiff"), "--truth",
                         str(scan / "truth"), "--report", str(tmp / "eval.json")])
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
    print(f"worst RMS/bound {worst['ratio']:.3f}, worst gross-outlier fraction "
          f"{worst['gross']:.2e}, worst completeness {100 * worst['completeness']:.2f} %")


if __name__ == "__main__":
    main()
