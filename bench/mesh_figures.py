#!/usr/bin/python3
"""The pictures of docs/mesh.md, made with the `fringe` CLI as a user would run it.

  /usr/bin/python3 bench/mesh_figures.py [--build build] [--out docs/images]

1. mesh_smoothers.png: the face scene (640 px camera, 6 DN noise) meshed by `fringe reconstruct
   --mesh`, then each smoother through `fringe mesh --smooth ...`; every mesh shaded with a
   headlight at its vertices' camera pixels (the calibration's K), cropped to nose and eyes.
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


def shade(mesh_path, K, size, pixels=None):
    """Headlight-plus-side-light shading of each vertex at its camera pixel: `pixels` (the
    unsmoothed scan's, for smoothers that keep the vertices) or the projection with K
    (depth filters move points along their own rays, so their pixel stays)."""
    m = o3d.io.read_triangle_mesh(mesh_path)
    if not m.has_vertex_normals():
        m.compute_vertex_normals()
    v = np.asarray(m.vertices)
    n = np.asarray(m.vertex_normals)
    if pixels is not None and len(pixels[0]) == len(v):
        u, w = pixels
    else:
        u = np.rint(K[0, 0] * v[:, 0] / v[:, 2] + K[0, 2]).astype(int)
        w = np.rint(K[1, 1] * v[:, 1] / v[:, 2] + K[1, 2]).astype(int)
    light = np.array([-0.6, -0.55, -0.6])  # from the upper left, grazing: shows the noise
    light /= np.linalg.norm(light)
    level = np.clip(n @ light, 0, 1) ** 1.2
    image = np.full((size[1], size[0]), 30, np.uint8)
    ok = (u >= 0) & (u < size[0]) & (w >= 0) & (w < size[1])
    image[w[ok], u[ok]] = (40 + 215 * level[ok]).astype(np.uint8)
    return image, (u, w)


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
        size = (cal["camera"]["width"], cal["camera"]["height"])
        tiles = []
        pixels = None
        for label, spec in SMOOTHERS:
            path = f"{tmp}/scan.ply"
            if spec:
                path = f"{tmp}/{spec.split(':')[0]}.ply"
                run("mesh", f"{tmp}/xyz.tiff", "-o", path, "--smooth", spec)
            image, where = shade(path, K, size, pixels)
            if pixels is None:
                pixels = where
            h, w = image.shape
            crop = image[int(0.18 * h):int(0.62 * h), int(0.30 * w):int(0.70 * w)]
            crop = cv2.resize(crop, None, fx=1.5, fy=1.5, interpolation=cv2.INTER_NEAREST)
            tile = cv2.cvtColor(crop, cv2.COLOR_GRAY2BGR)
            cv2.rectangle(tile, (0, 0), (tile.shape[1], 26), (0, 0, 0), -1)
            cv2.putText(tile, label, (6, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1,
                        cv2.LINE_AA)
            tiles.append(tile)
        rows = [np.hstack(tiles[i:i + 3]) for i in range(0, len(tiles), 3)]
        cv2.imwrite(os.path.join(args.out, "mesh_smoothers.png"), np.vstack(rows))

        # A section through the eyes and nose tip (y = -20 mm in the camera frame).
        run("mesh", f"{tmp}/scan.ply", "-o", f"{tmp}/sec.ply", "--smooth", "taubin:iterations=10",
            "--section", "y=-20")
        shutil.copy(f"{tmp}/sec_section_1.svg", os.path.join(args.out, "mesh_section.svg"))
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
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
