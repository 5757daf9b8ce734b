#!/usr/bin/python3
"""Robustness and speed of spatial phase unwrapping, in the style of Strand & Taxt (1999).

Every cell of the benchmark is a family of wrapped phase maps with known absolute phase, one per
noise seed. Each method unwraps every map; the figures per cell and method are

  correct   fraction of the scored pixels whose 2π order is right after removing one 2π offset
            per connected region of the mask (one global offset for single-region cells: no
            spatial method can relate islands), mean over seeds (and the worst seed);
  wrong_max largest 4-connected region of wrong pixels, fraction of the scored pixels (mean);
  residues  residues of the wrapped input (2×2 loops summing to ±2π), mean;
  ms        median runtime per map (ours: in-process, from bench/unwrap_tool; peers: around
            the library call, conversions included).

Cells: noise sweep (σ of additive phase noise), fringe density sweep (peak slope, rad/px), holes
and islands in the mask, step discontinuities (a step ending inside the map), the synthetic sets
spiral, shear, noise (a patch of pure noise, scored outside it) and peaks, and virtual-scanner
scenes (4-step wrapped phase of bench/unwrap_tool simulate, the simulator's own noise). A timing
cell unwraps one map at 1280×1024.

Peers: scikit-image restoration.unwrap_phase (Herráez et al. 2002) and OpenCV
phase_unwrapping.HistogramPhaseUnwrapping (0/255 mask, one object per map, see
/work/shared/PEERS.md; its runtime explodes with noise, so it runs on --opencv-seeds seeds only).

  /usr/bin/python3 bench/unwrap_peers.py [--tool build/bench/unwrap_tool] [--size 256]
      [--seeds 50] [--opencv-seeds 3] [--timing-size 1280x1024] [--scenes face,demo]
      [--cells noise,density,...] [--json out.json]

Prints one Markdown table per cell and a summary of the targets (docs/unwrap.md).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
from skimage.restoration import unwrap_phase

TWO_PI = 2 * math.pi
OURS = ["scanline", "flood", "quality", "multilevel", "reliability", "goldstein", "wls", "tiled"]
PEERS = ["skimage", "opencv"]


def wrap(phi):
    return (phi + math.pi) % TWO_PI - math.pi


def peaks(rows, cols, slope):
    """MATLAB's peaks, scaled so that its steepest gradient is `slope` rad/px."""
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    u = 6 * x / (cols - 1) - 3
    v = 6 * y / (rows - 1) - 3
    z = (3 * (1 - u) ** 2 * np.exp(-u * u - (v + 1) ** 2)
         - 10 * (u / 5 - u ** 3 - v ** 5) * np.exp(-u * u - v * v)
         - np.exp(-(u + 1) ** 2 - v * v) / 3)
    gy, gx = np.gradient(z)
    return z * slope / np.hypot(gx, gy).max()


def spiral(rows, cols, slope):
    """A smooth swirl: radial ramp modulated by sin(3θ + r/15); no singularity (r·sin term)."""
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    dx, dy = x - cols / 2, y - rows / 2
    r = np.hypot(dx, dy)
    z = r * (1 + 0.4 * np.sin(3 * np.arctan2(dy, dx) + r / 15))
    gy, gx = np.gradient(z)
    return z * slope / np.hypot(gx, gy).max()


def shear(rows, cols, slope):
    """Two half planes with different slopes along x, joined along the middle row: the jump
    across that row grows with x, so paths crossing it far right go wrong (Strand & Taxt's
    shear)."""
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    return np.where(y < rows / 2, slope * 0.3 * x, slope * x) + 0.2 * y


def step(rows, cols, height):
    """A gentle ramp with a step of `height` rad along the left half of the middle row that ends
    at the centre (a dislocation: height·θ/2π around the end, continuous everywhere else), so a
    path around the end of the step gets every pixel right."""
    y, x = np.mgrid[0:rows, 0:cols].astype(np.float64)
    theta = np.arctan2(y - rows / 2 + 0.5, x - cols / 2 + 0.5)  # jump along the negative x axis
    return 0.3 * x + 0.2 * y + height * (theta + math.pi) / TWO_PI


def holes_mask(rows, cols, rng, count):
    mask = np.ones((rows, cols), np.uint8)
    for _ in range(count):
        c = (int(rng.integers(0, cols)), int(rng.integers(0, rows)))
        cv2.circle(mask, c, int(rng.integers(rows // 40 + 2, rows // 12 + 3)), 0, -1)
    return mask


def islands_mask(rows, cols, rng):
    """Four discs and a ring with gaps between them: five regions."""
    mask = np.zeros((rows, cols), np.uint8)
    for cy in (0.25, 0.75):
        for cx in (0.25, 0.75):
            jitter = rng.uniform(-0.03, 0.03, 2)
            cv2.circle(mask, (int((cx + jitter[0]) * cols), int((cy + jitter[1]) * rows)),
                       int(0.18 * rows), 1, -1)
    cv2.circle(mask, (cols // 2, rows // 2), int(0.08 * rows), 1, 3)
    return mask


class Cell:
    """One cell: name, generator(seed) -> (truth, wrapped, mask, score)."""

    def __init__(self, group, name, make):
        self.group, self.name, self.make = group, name, make


def synthetic_cells(size, groups):
    rows = cols = size
    cells = []

    def noisy(truth, sigma, rng, mask=None, score=None):
        wrapped = wrap(truth + rng.normal(0, sigma, truth.shape)) if sigma > 0 else wrap(truth)
        mask = np.ones(truth.shape, np.uint8) if mask is None else mask
        return truth, wrapped.astype(np.float32), mask, mask.astype(bool) if score is None else score

    base = peaks(rows, cols, 1.0)
    if "noise" in groups:
        for sigma in (0.0, 0.3, 0.6, 0.9):
            cells.append(Cell("noise", f"peaks σ={sigma}",
                              lambda s, sigma=sigma: noisy(base, sigma, np.random.default_rng(s))))
    if "density" in groups:
        for slope in (0.5, 1.5, 2.0, 2.5):
            t = peaks(rows, cols, slope)
            cells.append(Cell("density", f"peaks slope={slope} σ=0.2",
                              lambda s, t=t: noisy(t, 0.2, np.random.default_rng(s))))
    if "holes" in groups:
        def holes(s):
            rng = np.random.default_rng(s)
            return noisy(base, 0.3, rng, holes_mask(rows, cols, rng, 12))
        cells.append(Cell("holes", "peaks σ=0.3, 12 holes", holes))

        def islands(s):
            rng = np.random.default_rng(s)
            return noisy(base, 0.3, rng, islands_mask(rows, cols, rng))
        cells.append(Cell("holes", "peaks σ=0.3, 5 islands", islands))
    if "steps" in groups:
        for height in (0.5 * math.pi, 1.5 * math.pi, 3.0 * math.pi):
            t = step(rows, cols, height)
            cells.append(Cell("steps", f"step {height / math.pi:.1f}π σ=0.2",
                              lambda s, t=t: noisy(t, 0.2, np.random.default_rng(s))))
    if "sets" in groups:
        sp = spiral(rows, cols, 1.2)
        cells.append(Cell("sets", "spiral σ=0.3", lambda s: noisy(sp, 0.3, np.random.default_rng(s))))
        sh = shear(rows, cols, 1.0)
        cells.append(Cell("sets", "shear σ=0.2", lambda s: noisy(sh, 0.2, np.random.default_rng(s))))

        def noise_patch(s):
            rng = np.random.default_rng(s)
            truth, wrapped, mask, _ = noisy(base, 0.2, rng)
            a, b = rows // 2 - rows // 8, rows // 2 + rows // 8
            wrapped[a:b, a:b] = rng.uniform(-math.pi, math.pi, (b - a, b - a)).astype(np.float32)
            score = np.ones(truth.shape, bool)
            score[a:b, a:b] = False
            return truth, wrapped, mask, score
        cells.append(Cell("sets", "noise patch (scored outside)", noise_patch))
        cells.append(Cell("sets", "peaks σ=0.5", lambda s: noisy(base, 0.5, np.random.default_rng(s))))
    return cells


def run_ours(tool, maps, methods, repeat, workdir, quality=None):
    """Unwraps `maps` (list of (wrapped, mask)) with our methods; returns {method: [(phase, ms)]}."""
    rows, cols = maps[0][0].shape
    w = os.path.join(workdir, "w.f32")
    m = os.path.join(workdir, "m.u8")
    np.stack([a for a, _ in maps]).astype(np.float32).tofile(w)
    np.stack([b for _, b in maps]).astype(np.uint8).tofile(m)
    prefix = os.path.join(workdir, "out")
    cmd = [tool, "unwrap", "--input", w, "--mask", m, "--rows", str(rows), "--cols", str(cols),
           "--count", str(len(maps)), "--methods", ",".join(methods), "--output", prefix,
           "--repeat", str(repeat)]
    if quality is not None:
        q = os.path.join(workdir, "q.f32")
        np.stack(quality).astype(np.float32).tofile(q)
        cmd += ["--quality", q]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    times = {}
    for line in out.splitlines():
        rec = json.loads(line)
        times.setdefault(rec["method"], []).append((rec["ms"], rec["cpu_ms"]))
    result = {}
    for method in methods:
        phases = np.fromfile(f"{prefix}_{method}.f32", np.float32).reshape(len(maps), rows, cols)
        result[method] = list(zip(phases, times[method]))
    return result


def run_skimage(wrapped, mask):
    t, c = time.perf_counter(), time.process_time()
    out = unwrap_phase(np.ma.masked_array(wrapped, mask=mask == 0))
    ms = ((time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3)
    return np.ma.filled(out.astype(np.float32), np.nan), ms


def run_opencv(wrapped, mask):
    rows, cols = wrapped.shape
    t, c = time.perf_counter(), time.process_time()
    params = cv2.phase_unwrapping.HistogramPhaseUnwrapping.Params()
    params.width, params.height = cols, rows
    pu = cv2.phase_unwrapping.HistogramPhaseUnwrapping.create(params)
    out = pu.unwrapPhaseMap(np.ascontiguousarray(wrapped, np.float32),
                            shadowMask=(mask * 255).astype(np.uint8))
    ms = ((time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3)
    return np.where(mask > 0, out, np.nan).astype(np.float32), ms


def residues(wrapped, mask):
    a, b = wrapped[:-1, :], wrapped[1:, :]
    s = (wrap(a[:, 1:] - a[:, :-1]) + wrap(b[:, 1:] - a[:, 1:]) + wrap(b[:, :-1] - b[:, 1:])
         + wrap(a[:, :-1] - b[:, :-1]))
    ok = mask[:-1, :-1] & mask[:-1, 1:] & mask[1:, :-1] & mask[1:, 1:]
    return int(np.count_nonzero((np.abs(s) > math.pi) & (ok > 0)))


def score(phase, truth, mask, scored):
    """(fraction correct, largest wrong region fraction) with one offset per mask region."""
    sel = scored & (mask > 0) & np.isfinite(truth)
    total = int(np.count_nonzero(sel))
    if total == 0:
        return float("nan"), float("nan")
    count, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
    order = np.where(np.isfinite(phase), np.round((phase - truth) / TWO_PI), np.nan)
    wrong = np.zeros(mask.shape, np.uint8)
    for region in range(1, count):
        in_region = sel & (labels == region)
        if not in_region.any():
            continue
        k = order[in_region]
        finite = k[np.isfinite(k)]
        if finite.size == 0:
            wrong[in_region] = 1
            continue
        values, counts = np.unique(finite, return_counts=True)
        best = values[np.argmax(counts)]
        wrong[in_region & ~(order == best)] = 1
    bad = int(np.count_nonzero(wrong))
    largest = 0
    if bad:
        n, lab, stats, _ = cv2.connectedComponentsWithStats(wrong, connectivity=4)
        largest = int(stats[1:, cv2.CC_STAT_AREA].max())
    return 1.0 - bad / total, largest / total


def evaluate(cell_name, maps, tool, methods, opencv_seeds, workdir, repeat=1, quality=None):
    """maps: list of (truth, wrapped, mask, scored). Returns {method: figures}."""
    rows = {}
    ours = run_ours(tool, [(w, m) for _, w, m, _ in maps], methods, repeat, workdir, quality)
    res = [residues(w, m) for _, w, m, _ in maps]
    for method in methods:
        figs = [score(p, t, m, s) for (p, _), (t, _, m, s) in zip(ours[method], maps)]
        rows[method] = summarise(figs, [ms for _, ms in ours[method]], res)
    sk = [run_skimage(w, m) for _, w, m, _ in maps]
    rows["skimage"] = summarise([score(p, t, m, s) for (p, _), (t, _, m, s) in zip(sk, maps)],
                                [ms for _, ms in sk], res)
    if opencv_seeds > 0:
        sub = maps[:opencv_seeds]
        cvr = [run_opencv(w, m) for _, w, m, _ in sub]
        rows["opencv"] = summarise([score(p, t, m, s) for (p, _), (t, _, m, s) in zip(cvr, sub)],
                                   [ms for _, ms in cvr], res[:opencv_seeds])
    return rows


def summarise(figs, times, res):
    """times: (wall ms, CPU ms) per map."""
    correct = [c for c, _ in figs]
    return {"correct": float(np.mean(correct)), "worst": float(np.min(correct)),
            "wrong_max": float(np.mean([w for _, w in figs])), "residues": float(np.mean(res)),
            "ms": float(np.median([t for t, _ in times])),
            "cpu_ms": float(np.median([c for _, c in times])), "maps": len(figs)}


def print_table(title, rows):
    print(f"\n#### {title}\n")
    print("| method | correct (mean) | worst seed | largest wrong region | residues | ms (median) "
          "| CPU ms | maps |")
    print("|---|---|---|---|---|---|---|---|")
    for method, r in rows.items():
        print(f"| {method} | {r['correct']:.5f} | {r['worst']:.5f} | {r['wrong_max']:.5f} | "
              f"{r['residues']:.0f} | {r['ms']:.2f} | {r['cpu_ms']:.2f} | {r['maps']} |")
    sys.stdout.flush()


def scene_maps(tool, scene, width, seeds, workdir):
    prefix = os.path.join(workdir, scene)
    out = subprocess.run([tool, "simulate", "--scene", scene, "--width", str(width), "--periods",
                          "32", "--steps", "4", "--sigma", "2", "--seeds", str(seeds),
                          "--output", prefix], check=True, capture_output=True, text=True).stdout
    info = json.loads(out)
    rows, cols, count = info["rows"], info["cols"], info["count"]
    shape = (count, rows, cols)
    wrapped = np.fromfile(prefix + "_wrapped.f32", np.float32).reshape(shape)
    mask = np.fromfile(prefix + "_mask.u8", np.uint8).reshape(shape)
    truth = np.fromfile(prefix + "_truth.f32", np.float32).reshape(shape)
    modulation = np.fromfile(prefix + "_modulation.f32", np.float32).reshape(shape)
    maps = []
    for i in range(count):
        m = (mask[i] > 0) & np.isfinite(truth[i])
        w = np.where(m, wrapped[i], 0).astype(np.float32)
        maps.append((truth[i].astype(np.float64), w, m.astype(np.uint8), m))
    return maps, [modulation[i] for i in range(count)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    ap.add_argument("--tool", default=os.path.join(root, "build", "bench", "unwrap_tool"))
    ap.add_argument("--size", type=int, default=256, help="synthetic maps are size×size")
    ap.add_argument("--seeds", type=int, default=50, help="noise seeds per cell")
    ap.add_argument("--opencv-seeds", type=int, default=3,
                    help="seeds per cell for OpenCV (minutes per noisy map at large sizes)")
    ap.add_argument("--cells", default="noise,density,holes,steps,sets,scenes,timing")
    ap.add_argument("--scenes", default="face,demo")
    ap.add_argument("--scene-width", type=int, default=640)
    ap.add_argument("--scene-seeds", type=int, default=10)
    ap.add_argument("--timing-size", default="1280x1024")
    ap.add_argument("--timing-repeat", type=int, default=5)
    ap.add_argument("--methods", default=",".join(OURS))
    ap.add_argument("--json", help="write every figure to this file")
    args = ap.parse_args()
    groups = set(args.cells.split(","))
    methods = args.methods.split(",")
    cv2.setNumThreads(2)
    everything = {}
    with tempfile.TemporaryDirectory() as workdir:
        for cell in synthetic_cells(args.size, groups):
            maps = [cell.make(s) for s in range(args.seeds)]
            rows = evaluate(cell.name, maps, args.tool, methods, args.opencv_seeds, workdir)
            everything[cell.name] = rows
            print_table(f"{cell.group}: {cell.name} ({args.size}×{args.size}, {args.seeds} seeds)",
                        rows)
        if "scenes" in groups:
            for scene in args.scenes.split(","):
                maps, modulation = scene_maps(args.tool, scene, args.scene_width,
                                              args.scene_seeds, workdir)
                name = f"scene {scene}"
                rows = evaluate(name, maps, args.tool, methods, args.opencv_seeds, workdir)
                # Multilevel with the modulation as its quality (what a scan provides).
                mod = run_ours(args.tool, [(w, m) for _, w, m, _ in maps], ["multilevel"], 1,
                               workdir, modulation)["multilevel"]
                res = [residues(w, m) for _, w, m, _ in maps]
                rows["multilevel (modulation)"] = summarise(
                    [score(p, t, m, s) for (p, _), (t, _, m, s) in zip(mod, maps)],
                    [ms for _, ms in mod], res)
                everything[name] = rows
                h, w = maps[0][1].shape
                print_table(f"scene: {scene} ({w}×{h}, 4-step, 32 periods, σ 2 DN, "
                            f"{len(maps)} seeds)", rows)
        if "timing" in groups:
            cols, rows_ = (int(v) for v in args.timing_size.split("x"))
            for sigma in (0.0, 0.3):
                t = peaks(rows_, cols, 0.8)
                rng = np.random.default_rng(7)
                w = wrap(t + (rng.normal(0, sigma, t.shape) if sigma else 0)).astype(np.float32)
                maps = [(t, w, np.ones(t.shape, np.uint8), np.ones(t.shape, bool))]
                name = f"timing {cols}×{rows_} σ={sigma}"
                rows = evaluate(name, maps, args.tool, methods, 1 if sigma == 0 else 0, workdir,
                                repeat=args.timing_repeat)
                everything[name] = rows
                print_table(name + " (ours: median of --timing-repeat runs; peers: one run)", rows)
    print("\n#### Targets\n")
    for name, rows in everything.items():
        if "skimage" not in rows:
            continue
        sk = rows["skimage"]
        verdict = []
        for method in ("reliability", "multilevel", "tiled"):
            if method in rows:
                r = rows[method]
                ok = r["correct"] >= sk["correct"] - 1e-12
                verdict.append(f"{method} {'≥' if ok else '<'} skimage "
                               f"({r['correct']:.5f} vs {sk['correct']:.5f}), "
                               f"{sk['ms'] / max(r['ms'], 1e-9):.1f}× faster "
                               f"(CPU {sk['cpu_ms'] / max(r['cpu_ms'], 1e-9):.1f}×)")
        print(f"- {name}: " + "; ".join(verdict))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(everything, f, indent=1)


if __name__ == "__main__":
    main()
