#!/usr/bin/env python3
"""Full-arch accuracy of the virtual intraoral scanner, measured the way dental studies do.

  bench/ios_accuracy.py --fringe build/apps/cli/fringe --out /tmp/ios_accuracy [--seeds 5] \
      [--scan-flags "--camera-width 320 --speed 20 --rate 8"]

Runs `fringe ios scan` on generated arches and prints markdown tables:
  * trueness over arch seeds 1..N (upper jaw, every error source on);
  * precision over N repeated scans of arch seed 1 (hand seeds 1..N);
  * the error budget on arch seed 1: each error source switched off in turn, and the
    enamel's sub-surface scattering switched on;
  * the per-stage times per patch.
"""
import argparse
import json
import os
import subprocess
import sys
import time


SCAN_FLAGS = []


def scan(fringe, folder, jaw, seed, extra=(), hand_seed=None):
    report = os.path.join(folder, jaw, "report.json")
    if os.path.exists(report):
        return json.load(open(report))
    cmd = [fringe, "-q", "ios", "scan", "--jaw", jaw, "--seed", str(seed), "--chart", "bench", "-o", folder]
    if hand_seed is not None:
        cmd += ["--hand-seed", str(hand_seed)]
    cmd += SCAN_FLAGS + list(extra)
    start = time.time()
    subprocess.run(cmd, check=True)
    print(f"  {' '.join(cmd[3:])}: {time.time() - start:.0f} s", file=sys.stderr)
    return json.load(open(report))


def um(x):
    return f"{x:.1f}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fringe", default="build/apps/cli/fringe")
    ap.add_argument("--out", default="/tmp/ios_accuracy")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--jaw", default="upper")
    ap.add_argument("--skip-budget", action="store_true")
    ap.add_argument("--scan-flags", default="",
                    help="flags for every `fringe ios scan`, e.g. \"--camera-width 320 --speed 20 --rate 8\"")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    SCAN_FLAGS.extend(a.scan_flags.split())
    print(f"`fringe ios scan` flags: {a.scan_flags or '(defaults)'}\n")

    print(f"## Trueness, {a.jaw} jaw, arch seeds 1–{a.seeds}\n")
    print("| arch seed | patches (accepted) | scan s | RMS µm | (P90−P10)/2 µm | mean µm | worst tooth RMS µm | cross-arch errors µm |")
    print("|---|---|---|---|---|---|---|---|")
    truenesses, times = [], []
    for seed in range(1, a.seeds + 1):
        r = scan(a.fringe, os.path.join(a.out, f"arch{seed}"), a.jaw, seed)
        t = r["trueness"]
        truenesses.append(t)
        times.append(r["times"])
        worst = max(x["rms_um"] for x in t["teeth"]) if t["teeth"] else float("nan")
        cross = ", ".join(f"{c['a']}–{c['b']} {c['error_um']:+.1f}" for c in t["cross_arch"])
        print(f"| {seed} | {r['patches']} ({r['accepted']}) | {r['scan_duration_s']:.1f} | {um(t['rms_um'])} | "
              f"{um(t['range_um'])} | {t['mean_um']:+.1f} | {um(worst)} | {cross} |")
    rms = [t["rms_um"] for t in truenesses]
    cross_all = [abs(c["error_um"]) for t in truenesses for c in t["cross_arch"] if c["error_um"] == c["error_um"]]
    print(f"\nmean trueness RMS {sum(rms) / len(rms):.1f} µm (max {max(rms):.1f}); "
          f"largest cross-arch error {max(cross_all) if cross_all else float('nan'):.1f} µm\n")

    print(f"## Precision, arch seed 1, hand seeds 1–{a.seeds}\n")
    sessions = []
    for h in range(1, a.seeds + 1):
        folder = os.path.join(a.out, "arch1" if h == 1 else f"arch1_hand{h}")
        scan(a.fringe, folder, a.jaw, 1, hand_seed=None if h == 1 else h)
        sessions.append(folder)
    p = json.loads(subprocess.run([a.fringe, "-q", "ios", "precision", *sessions, "--jaw", a.jaw, "--json"],
                                  check=True, capture_output=True, text=True).stdout)
    print(f"{len(p['pairs'])} pairs: mean RMS {p['mean_rms_um']:.1f} µm, max {p['max_rms_um']:.1f} µm, "
          f"mean (P90−P10)/2 {p['mean_range_um']:.1f} µm\n")

    if not a.skip_budget:
        print("## Error budget, arch seed 1 (each source switched off in turn)\n")
        print("| run | RMS µm | (P90−P10)/2 µm | cross-arch errors µm |")
        print("|---|---|---|---|")
        runs = [("everything on", []), ("no sensor noise", ["--no-noise"]),
                ("no motion during a patch", ["--no-motion"]),
                ("no registration drift (true poses)", ["--no-drift"]),
                ("enamel sub-surface scattering f = 0.5, σ = 0.1 mm", ["--subsurface", "0.5"])]
        for name, flags in runs:
            folder = os.path.join(a.out, "arch1" if not flags else "budget_" + "_".join(f.strip("-") for f in flags))
            t = scan(a.fringe, folder, a.jaw, 1, flags)["trueness"]
            cross = ", ".join(f"{c['a']}–{c['b']} {c['error_um']:+.1f}" for c in t["cross_arch"])
            print(f"| {name} | {um(t['rms_um'])} | {um(t['range_um'])} | {cross} |")
        print()

    print("## Per patch (median over the trueness runs), ms\n")
    keys = ["reconstruct_ms_per_patch", "register_ms_per_patch", "fuse_ms_per_patch", "median_patch_ms"]
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    med = lambda v: sorted(v)[len(v) // 2]
    print("| " + " | ".join(f"{med([x[k] for x in times]):.1f}" for k in keys) + " |")


if __name__ == "__main__":
    main()
