#!/usr/bin/python3
"""The mesh kernels at scanner resolution against Open3D's own Python calls, in one script.

A virtual scan at 1280×1024 (the built-in scene, `fringe simulate` + `fringe reconstruct
--xyz-map`) is the input. bench/mesh_tool times our kernels in-process (median of --repeat
runs after a warm-up) and writes the cloud and mesh it ran on; this script then runs Open3D's
Python on the same files:

  organized triangulation   ours only (Open3D has no organized-map mesher): a new mesh per
                            call, and the streaming form reusing mesh and scratch
  statistical outliers      ours on pixel windows and on Open3D's k-d tree (C++), against
                            open3d PointCloud.remove_statistical_outlier(k, std)
  radius outliers           the same against remove_radius_outlier(n, r)
  Taubin, 10 iterations     ours against TriangleMesh.filter_smooth_taubin(10), same λ, μ
                            (Open3D weighs each neighbour by its inverse distance, ours
                            uniformly as Taubin 1995: the results differ by µm)

"same" is the fraction of points on which our kept/removed decision equals Open3D's.

  /usr/bin/python3 bench/mesh_peers.py [--build build] [--scene demo] [--repeat 5]
      [--k 4] [--std 1] [--radius-mm 0.5] [--neighbours 2] [--json out.json]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import open3d as o3d


def median_time(repeat, fn):
    fn()  # warm-up, as mesh_tool does
    times = []
    result = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = fn()
        times.append(1000.0 * (time.perf_counter() - t0))
    return float(np.median(times)), result


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--scene", default="demo")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--peer-repeat", type=int, default=3, help="runs of the slow Open3D calls")
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--std", type=float, default=1.0)
    ap.add_argument("--radius-mm", type=float, default=0.5)
    ap.add_argument("--neighbours", type=int, default=2)
    ap.add_argument("--json")
    args = ap.parse_args()
    fringe = os.path.join(args.build, "apps/cli/fringe")
    tool = os.path.join(args.build, "bench/mesh_tool")
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([fringe, "-q", "simulate", "--scene", args.scene, "-o", f"{tmp}/sim"],
                       check=True, stdout=subprocess.DEVNULL)
        subprocess.run([fringe, "-q", "reconstruct", f"{tmp}/sim/scan.json", "--xyz-map",
                        f"{tmp}/xyz.tiff"], check=True, stdout=subprocess.DEVNULL)
        out = subprocess.run([tool, "--xyz", f"{tmp}/xyz.tiff", "--output", f"{tmp}/out",
                              "--repeat", str(args.repeat), "--k", str(args.k), "--std", str(args.std),
                              "--radius-mm", str(args.radius_mm), "--neighbours", str(args.neighbours)],
                             check=True, capture_output=True, text=True).stdout
        ours = {}
        for line in out.splitlines():
            row = json.loads(line)
            ours[row["kernel"]] = row
        cloud = o3d.io.read_point_cloud(f"{tmp}/out/cloud.ply")
        n = len(cloud.points)
        rows = []

        def mask_of(indices):
            m = np.zeros(n, np.uint8)
            m[np.asarray(indices, dtype=np.int64)] = 1
            return m

        t = ours["organized-triangulation"]
        rows.append(("organized triangulation (new mesh per call)", t["ms"], None, None,
                     f'{t["triangles"]} triangles from {t["points"]} points'))
        t = ours["organized-triangulation-reused"]
        rows.append(("organized triangulation (mesh + workspace reused, a stream of frames)",
                     t["ms"], None, None, "no fresh pages to fault in"))
        for name, call in (
                ("statistical", lambda: cloud.remove_statistical_outlier(args.k, args.std)[1]),
                ("radius", lambda: cloud.remove_radius_outlier(args.neighbours, args.radius_mm)[1])):
            peer_ms, kept = median_time(args.peer_repeat, call)
            peer = mask_of(kept)
            for version in ("organized", "kdtree"):
                mask = np.fromfile(f"{tmp}/out/inliers_{version}_{name}.u8", np.uint8)
                same = float(np.mean(mask == peer))
                row = ours[f"{version}-{name}"]
                label = "pixel windows" if version == "organized" else "k-d tree (Open3D C++)"
                rows.append((f"{name} outliers, {label}", row["ms"], peer_ms, same,
                             f'removed {row["removed"]} (Open3D {n - int(peer.sum())})'))
        mesh = o3d.io.read_triangle_mesh(f"{tmp}/out/mesh.ply")
        peer_ms, smoothed = median_time(args.peer_repeat, lambda: mesh.filter_smooth_taubin(10, 0.5, -0.53))
        ours_smoothed = o3d.io.read_triangle_mesh(f"{tmp}/out/taubin.ply")
        diff = np.linalg.norm(np.asarray(ours_smoothed.vertices) - np.asarray(smoothed.vertices), axis=1)
        rows.append(("Taubin ×10 (λ 0.5, μ −0.53)", ours["taubin-10"]["ms"], peer_ms, None,
                     f'{ours["taubin-10"]["vertices"]} vertices; ours − Open3D: RMS {np.sqrt(np.mean(diff**2))*1000:.2f} µm'))
    print(f"# mesh kernels, scene {args.scene} at 1280×1024, {n} points "
          f"({os.cpu_count()} cores, Open3D {o3d.__version__})\n")
    print("| kernel | ours ms | Open3D ms | Open3D / ours | same decisions | notes |")
    print("|---|---:|---:|---:|---:|---|")
    for name, ms, peer, same, note in rows:
        peer_text = f"{peer:.0f}" if peer else "–"
        ratio = f"{peer / ms:.1f}×" if peer else "–"
        same_text = f"{same * 100:.3f} %" if same is not None else "–"
        print(f"| {name} | {ms:.1f} | {peer_text} | {ratio} | {same_text} | {note} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "points": n}, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
