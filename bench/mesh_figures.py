#!/usr/bin/python3
"""The pictures of docs/mesh.md, made with the `fringe` CLI as a user would run it.

  /usr/bin/python3 bench/mesh_figures.py [--build build] [--out docs/images]

1. mesh_smoothers.png: the face scene (640 px camera, 6 DN noise) meshed by `fringe reconstruct
   --mesh`, then each smoother through `fringe mesh --smooth ...`; every vertex's signed depth
   error against the simulator's exact surface along its viewing ray, with the RMS.
2. mesh_section.png / mesh_section.svg: `fringe mesh --section y=...` through the face (the SVG
   is fringe's own; the PNG plots its CSV).
"""

import argparse
import csv
import json
import os
import shutil
import subprocess
import tempfile

import cv2
import numpy as np
import open3d as o3d

SMOOTHERS = [
    ("scan (no smoothing)", None),
    ("laplacian x10", "laplacian:iterations=10"),
    ("taubin x10", "taubin:iterations=10"),
    ("hc x10", "hc:iterations=10"),
    ("curvature-flow x3", "curvature-flow:iterations=3"),
    ("fairing x5", "fairing:iterations=5"),
    ("bilateral x5", "bilateral:iterations=5"),
    ("depth-median r=1 x3", "depth-median:radius=1,iterations=3"),
    ("susan x3", "susan:iterations=3"),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="docs/images")
    args = ap.parse_args()
    fringe = os.path.join(args.build, "apps/cli/fringe")
    os.makedirs(args.out, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        run = lambda *a: subprocess.run([fringe, "-q", *a], check=True, stdout=subprocess.DEVNULL)
        run("simulate", "--scene", "face", "--camera-width", "640", "--noise", "6", "-o", f"{tmp}/sim")
        run("reconstruct", f"{tmp}/sim/scan.json", "--xyz-map", f"{tmp}/xyz.tiff", "--mesh", f"{tmp}/scan.ply")
        cal = json.load(open(f"{tmp}/sim/calibration.json"))
        K = np.array(cal["camera"]["K"], float)
        dist = np.array(cal["camera"].get("dist", []), float)  # the camera's lens distortion
        size = (cal["camera"]["width"], cal["camera"]["height"])
        # Signed depth error of every vertex against the exact surface (the simulator's
        # truth map; OpenCV reads its x, y, z samples as z, y, x).
        truth_z = cv2.imread(f"{tmp}/sim/truth/xyz.tiff", cv2.IMREAD_UNCHANGED)[:, :, 0]
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(3, 3, figsize=(11, 10.2), dpi=100)
        limit = None
        for ax, (label, spec) in zip(axes.ravel(), SMOOTHERS):
            path = f"{tmp}/scan.ply"
            if spec:
                path = f"{tmp}/{spec.split(':')[0]}.ply"
                run("mesh", f"{tmp}/xyz.tiff", "-o", path, "--smooth", spec)
            m = o3d.io.read_triangle_mesh(path)
            v = np.asarray(m.vertices)
            # Each vertex's error is measured along its own viewing ray: the exact surface's
            # depth interpolated at the vertex's (sub-pixel) projection; shown at that pixel.
            projected, _ = cv2.projectPoints(v.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, dist)
            us = projected[:, 0, 0].astype(np.float32)
            ws = projected[:, 0, 1].astype(np.float32)
            n = len(us)
            side = int(np.ceil(np.sqrt(n)))  # remap wants maps under 32767 on a side
            pad = side * side - n
            map_u = np.pad(us, (0, pad), constant_values=-1).reshape(side, side)
            map_w = np.pad(ws, (0, pad), constant_values=-1).reshape(side, side)
            z_true = cv2.remap(truth_z, map_u, map_w, cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=float("nan")).ravel()[:n]
            u = np.rint(us).astype(int)
            w = np.rint(ws).astype(int)
            error = np.full(truth_z.shape, np.nan, np.float32)
            ok = (u >= 0) & (u < size[0]) & (w >= 0) & (w < size[1]) & np.isfinite(z_true)
            error[w[ok], u[ok]] = v[ok, 2] - z_true[ok]
            h, wd = error.shape
            crop = error[int(0.12 * h):int(0.80 * h), int(0.28 * wd):int(0.72 * wd)]
            finite = crop[np.isfinite(crop)]
            rms = float(np.sqrt(np.mean(finite ** 2)))
            if limit is None:
                limit = 2.5 * rms  # ±2.5 σ of the unsmoothed scan
            image = ax.imshow(crop, cmap="RdBu_r", vmin=-limit, vmax=limit, interpolation="nearest")
            ax.set_title(f"{label}\nRMS {rms * 1000:.1f} µm", fontsize=10)
            ax.set_xticks([])
            ax.set_yticks([])
        fig.suptitle("Depth error against the exact surface, face scene, 640 px, 6 DN noise "
                     "(fringe reconstruct --mesh, fringe mesh --smooth ...)", fontsize=11)
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.6, label="z − z_true (mm)")
        fig.savefig(os.path.join(args.out, "mesh_smoothers.png"))
        plt.close(fig)

        # A section through the eyes and nose tip (y = -20 mm in the camera frame).
        run("mesh", f"{tmp}/scan.ply", "-o", f"{tmp}/sec.ply", "--smooth", "taubin:iterations=10",
            "--section", "y=-20")
        shutil.copy(f"{tmp}/sec_section_1.svg", os.path.join(args.out, "mesh_section.svg"))
        lines = {}
        for row in csv.DictReader(open(f"{tmp}/sec_section_1.csv")):
            lines.setdefault(int(row["polyline"]), []).append((float(row["x_mm"]), float(row["z_mm"])))
        fig, ax = plt.subplots(figsize=(8, 3.2), dpi=110)
        for i, pts in sorted(lines.items()):
            p = np.array(pts)
            ax.plot(p[:, 0], p[:, 1], lw=1.2, label=f"polyline {i} ({len(p)} points)")
        ax.set_xlabel("x (mm, camera frame)")
        ax.set_ylabel("z (mm, depth)")
        ax.invert_yaxis()
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title("fringe mesh face.ply --smooth taubin:iterations=10 --section y=-20")
        ax.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        fig.savefig(os.path.join(args.out, "mesh_section.png"))


if __name__ == "__main__":
    main()
