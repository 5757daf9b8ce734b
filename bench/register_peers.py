#!/usr/bin/python3
"""Pairwise and global registration of real multi-view scans against Open3D's Python, in one script.

A turntable scan of a closed object on the virtual scanner (`fringe scan-360`: views 360/N
degrees apart, 1° angle error) gives pairs of overlapping views with their true relative
poses. For view pairs one and two steps apart (about 70 % and 40 % overlap):

  noise-free   the views' exact surface points (truth/xyz.tiff, lit pixels): what the
               registration itself adds
  noisy        the reconstructed views (xyz.tiff)

both voxel-downsampled alike and started from the turntable's nominal relative pose. Our
`fringe register` (point-to-point, point-to-plane, filtered) and Open3D's registration_icp
(point-to-point, point-to-plane; normals from 30 neighbours) get the same views, gate and
start. The error of a pose is its rotation angle against the truth and the RMS displacement
of the source points.

Then: the covariance each registration reports against the errors it makes, over `--seeds`
noise draws (Gaussian noise of the view's predicted σ along the camera rays on the exact
points of both views; mean of eᵀC⁻¹e, 6 for a consistent covariance), and global
registration (`fringe register --global`, FPFH + RANSAC) from `--starts` uniformly random
rotations and translations, beside Open3D's RANSAC on the same features' inputs.

  /usr/bin/python3 bench/register_peers.py [--build build] [--scene tooth-360]
      [--views 12] [--pairs 6] [--seeds 20] [--starts 100] [--json out.json]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import cv2
import numpy as np
import open3d as o3d


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()}")
    return r.stdout


def pose_json(path, key):
    return np.array(json.load(open(path))[key], dtype=float)


def rotation_deg(a, b):
    r = a[:3, :3].T @ b[:3, :3]
    return float(np.degrees(np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))))


def displacement_mm(points, a, b):
    pa = points @ a[:3, :3].T + a[:3, 3]
    pb = points @ b[:3, :3].T + b[:3, 3]
    return float(np.sqrt(np.mean(np.sum((pa - pb) ** 2, axis=1))))


def view_points(folder, truth):
    if truth:
        xyz = cv2.imread(os.path.join(folder, "truth", "xyz.tiff"), cv2.IMREAD_UNCHANGED)
        mask = cv2.imread(os.path.join(folder, "truth", "mask.png"), cv2.IMREAD_UNCHANGED) > 0
    else:
        xyz = cv2.imread(os.path.join(folder, "xyz.tiff"), cv2.IMREAD_UNCHANGED)
        mask = np.isfinite(xyz[..., 2])
    xyz = xyz[..., ::-1]  # OpenCV's TIFF codec stores the channels as BGR: back to x, y, z
    p = xyz[mask & np.isfinite(xyz).all(axis=2)].astype(np.float64)
    return p


def downsample(points, voxel):
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    return np.asarray(cloud.voxel_down_sample(voxel).points)


def write_ply(points, path):
    o3d.io.write_point_cloud(path, o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)))


def open3d_icp(source, target, init, gate, method, iterations):
    s = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    t = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    t.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(30))
    estimation = (o3d.pipelines.registration.TransformationEstimationPointToPlane()
                  if method == "point-to-plane" else
                  o3d.pipelines.registration.TransformationEstimationPointToPoint())
    criteria = o3d.pipelines.registration.ICPConvergenceCriteria(1e-9, 1e-9, iterations)
    r = o3d.pipelines.registration.registration_icp(s, t, gate, init, estimation, criteria)
    return np.asarray(r.transformation)


def fringe_icp(fringe, source_ply, target_ply, init, gate, method, work, iterations):
    init_path = os.path.join(work, "init.json")
    json.dump({"matrix": init.tolist()}, open(init_path, "w"))
    out = os.path.join(work, "pose.json")
    run([fringe, "-q", "register", source_ply, target_ply, "-o", out, "--init", init_path,
         "--method", method, "--max-distance", str(gate), "--iterations", str(iterations)])
    r = json.load(open(out))
    return np.array(r["target_from_source"]), np.array(r["covariance"]), r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--scene", default="tooth-360")
    ap.add_argument("--views", type=int, default=12)
    ap.add_argument("--camera-width", type=int, default=0)
    ap.add_argument("--pairs", type=int, default=6, help="pairs per step (1 and 2 views apart)")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--starts", type=int, default=100)
    ap.add_argument("--scan", help="an existing scan-360 folder to reuse")
    ap.add_argument("--steps", default="1,2", help="pairs this many views apart")
    ap.add_argument("--voxel", type=float, default=0.0, help="mm; 0: 2 pixel footprints")
    ap.add_argument("--json")
    args = ap.parse_args()
    fringe = os.path.join(args.build, "apps/cli/fringe")
    work = tempfile.mkdtemp(prefix="register_peers_")
    scan = args.scan or os.path.join(work, "scan")
    if not args.scan:
        cmd = [fringe, "-q", "scan-360", "--scene", args.scene, "--views", str(args.views),
               "--no-register", "-o", scan]
        if args.camera_width:
            cmd += ["--camera-width", str(args.camera_width)]
        t0 = time.perf_counter()
        run(cmd)
        print(f"scan-360 {args.scene}, {args.views} views: {time.perf_counter() - t0:.0f} s")
    report = json.load(open(os.path.join(scan, "report.json")))
    views = report["views"]
    folders = [os.path.join(scan, f"view_{k:03d}") for k in range(views)]
    true = [pose_json(os.path.join(f, "pose.json"), "world_from_view") for f in folders]
    nominal = [pose_json(os.path.join(f, "pose.json"), "nominal_world_from_view") for f in folders]
    sigma = float(np.nanmedian([v["median_sigma_mm"] for v in report["poses"]["per_view"]]))
    # The registration voxel and gate as fringe merge chooses them: 2 pixel footprints, 8 voxels.
    xyz0 = cv2.imread(os.path.join(folders[0], "xyz.tiff"), cv2.IMREAD_UNCHANGED)
    calib = json.load(open(os.path.join(folders[0], "calibration.json")))
    fx = calib["camera"]["K"][0][0]
    ranges = np.linalg.norm(xyz0[np.isfinite(xyz0).all(axis=2)], axis=1)
    footprint = float(np.median(ranges)) / fx
    voxel = args.voxel if args.voxel > 0 else 2.0 * footprint
    gate = 8.0 * voxel
    print(f"views {views}, predicted single-view sigma {sigma * 1000:.2f} um, voxel {voxel:.4f} mm, gate {gate:.3f} mm")

    methods = [("fringe", "point-to-point"), ("fringe", "point-to-plane"), ("fringe", "filtered"),
               ("Open3D", "point-to-point"), ("Open3D", "point-to-plane")]
    results = {f"{who} {m}": {"noise-free": [], "noisy": []} for who, m in methods}
    overlaps = []
    steps = [int(x) for x in args.steps.split(",")]
    pairs = [(k, (k + step) % views) for step in steps
             for k in range(0, views, max(1, views // args.pairs))][: len(steps) * args.pairs]
    for kind in ("noise-free", "noisy"):
        for s, t in pairs:
            source = downsample(view_points(folders[s], kind == "noise-free"), voxel)
            target = downsample(view_points(folders[t], kind == "noise-free"), voxel)
            sp, tp = os.path.join(work, "s.ply"), os.path.join(work, "t.ply")
            write_ply(source, sp)
            write_ply(target, tp)
            truth = np.linalg.inv(true[t]) @ true[s]
            init = np.linalg.inv(nominal[t]) @ nominal[s]
            if kind == "noisy":
                moved = source @ truth[:3, :3].T + truth[:3, 3]
                tree = o3d.geometry.KDTreeFlann(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target)))
                near = sum(1 for p in moved if tree.search_knn_vector_3d(p, 1)[2][0] < (3 * voxel) ** 2)
                overlaps.append(near / len(moved))
            for who, m in methods:
                if who == "fringe":
                    pose, _, _ = fringe_icp(fringe, sp, tp, init, gate, m, work, 60)
                else:
                    pose = open3d_icp(source, target, init, gate, m, 300)
                results[f"{who} {m}"][kind].append((rotation_deg(pose, truth), displacement_mm(source, pose, truth)))
    print(f"\npairwise ICP, {len(pairs)} pairs ({min(overlaps) * 100:.0f}-{max(overlaps) * 100:.0f} % overlap), from the nominal pose "
          f"({np.median([rotation_deg(np.linalg.inv(nominal[t]) @ nominal[s], np.linalg.inv(true[t]) @ true[s]) for s, t in pairs]):.2f} deg off, median)")
    print("| ICP | noise-free median ° | noise-free max ° | noise-free max µm | noisy median ° | noisy max ° | noisy median µm | noisy max µm |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    table = {}
    for name, r in results.items():
        nf = np.array(r["noise-free"])
        ny = np.array(r["noisy"])
        row = {"noise_free_median_deg": float(np.median(nf[:, 0])), "noise_free_max_deg": float(nf[:, 0].max()),
               "noise_free_max_um": 1000 * float(nf[:, 1].max()),
               "noisy_median_deg": float(np.median(ny[:, 0])), "noisy_max_deg": float(ny[:, 0].max()),
               "noisy_median_um": 1000 * float(np.median(ny[:, 1])), "noisy_max_um": 1000 * float(ny[:, 1].max())}
        table[name] = row
        print(f"| {name} | {row['noise_free_median_deg']:.2e} | {row['noise_free_max_deg']:.2e} | {row['noise_free_max_um']:.3f} | "
              f"{row['noisy_median_deg']:.4f} | {row['noisy_max_deg']:.4f} | {row['noisy_median_um']:.2f} | {row['noisy_max_um']:.2f} |")

    if args.seeds == 0 and args.starts == 0:
        return
    # Covariance against the observed errors: Gaussian noise of the predicted σ along the rays
    # on both views' exact points, a fresh draw per seed.
    s, t = pairs[0]
    exact_s = downsample(view_points(folders[s], True), voxel)
    exact_t = downsample(view_points(folders[t], True), voxel)
    truth = np.linalg.inv(true[t]) @ true[s]
    init = np.linalg.inv(nominal[t]) @ nominal[s]
    chi2 = {"point-to-plane": [], "filtered": []}
    rng = np.random.default_rng(1)
    for seed in range(args.seeds):
        def noisy(p):
            rays = p / np.linalg.norm(p, axis=1, keepdims=True)
            return p + rays * rng.normal(0.0, sigma, (len(p), 1))
        sp, tp = os.path.join(work, "s.ply"), os.path.join(work, "t.ply")
        write_ply(noisy(exact_s), sp)
        write_ply(noisy(exact_t), tp)
        for m in chi2:
            pose, cov, _ = fringe_icp(fringe, sp, tp, init, gate, m, work, 60)
            delta = truth @ np.linalg.inv(pose)  # truth = δ · estimate
            angle = np.arccos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1, 1))
            w = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
            w = w / (2 * np.sin(angle)) * angle if angle > 1e-12 else 0.5 * w
            e = np.concatenate([w, delta[:3, 3]])
            chi2[m].append(float(e @ np.linalg.solve(cov, e)))
    print(f"\ncovariance vs observed errors, {args.seeds} noise draws (σ {sigma * 1000:.2f} µm on both views), pair {s}-{t}:")
    print("| ICP | mean eᵀC⁻¹e (6 = consistent) | implied σ ratio |")
    print("|---|---:|---:|")
    for m, v in chi2.items():
        print(f"| fringe {m} | {np.mean(v):.1f} | {np.sqrt(np.mean(v) / 6):.2f} |")

    # Global registration from random starts.
    source = downsample(view_points(folders[s], False), voxel)
    target = downsample(view_points(folders[t], False), voxel)
    tp = os.path.join(work, "t.ply")
    write_ply(target, tp)
    extent = float(np.linalg.norm(target.max(axis=0) - target.min(axis=0)))
    feature_voxel = extent / 40.0
    ok_fringe = ok_o3d = 0
    t_fringe = t_o3d = 0.0
    for k in range(args.starts):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        rot = o3d.geometry.get_rotation_matrix_from_quaternion(q)
        move = np.eye(4)
        move[:3, :3] = rot
        move[:3, 3] = rng.uniform(-extent, extent, 3)
        moved = source @ move[:3, :3].T + move[:3, 3]
        sp = os.path.join(work, "s.ply")
        write_ply(moved, sp)
        expected = truth @ np.linalg.inv(move)
        out = os.path.join(work, "g.json")
        t0 = time.perf_counter()
        r = subprocess.run([fringe, "-q", "register", sp, tp, "-o", out, "--global", "--voxel", str(feature_voxel),
                            "--max-distance", str(gate)], capture_output=True, text=True)
        t_fringe += time.perf_counter() - t0
        if r.returncode == 0:
            pose = np.array(json.load(open(out))["target_from_source"])
            ok_fringe += rotation_deg(pose, expected) < 1.0 and displacement_mm(moved, pose, expected) < 10 * voxel
        t0 = time.perf_counter()
        sc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(moved)).voxel_down_sample(feature_voxel)
        tc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target)).voxel_down_sample(feature_voxel)
        for c in (sc, tc):
            c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * feature_voxel, max_nn=30))
        fs = o3d.pipelines.registration.compute_fpfh_feature(sc, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * feature_voxel, max_nn=100))
        ft = o3d.pipelines.registration.compute_fpfh_feature(tc, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * feature_voxel, max_nn=100))
        g = o3d.pipelines.registration.registration_ransac_based_on_feature_matching(
            sc, tc, fs, ft, True, 1.5 * feature_voxel,
            o3d.pipelines.registration.TransformationEstimationPointToPoint(False), 3,
            [o3d.pipelines.registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
             o3d.pipelines.registration.CorrespondenceCheckerBasedOnDistance(1.5 * feature_voxel)],
            o3d.pipelines.registration.RANSACConvergenceCriteria(100000, 0.999))
        pose = open3d_icp(moved, target, np.asarray(g.transformation), gate, "point-to-plane", 100)
        t_o3d += time.perf_counter() - t0
        ok_o3d += rotation_deg(pose, expected) < 1.0 and displacement_mm(moved, pose, expected) < 10 * voxel
    print(f"\nglobal registration, {args.starts} uniformly random rotations and translations up to ±{extent:.0f} mm, "
          f"pair {s}-{t}, feature voxel {feature_voxel:.3f} mm (success: < 1° and < 10 voxels):")
    print("| | found | mean s per start |")
    print("|---|---:|---:|")
    print(f"| fringe register --global (FPFH + RANSAC, then ICP) | {ok_fringe}/{args.starts} | {t_fringe / args.starts:.2f} |")
    print(f"| Open3D Python (FPFH + RANSAC, then point-to-plane ICP) | {ok_o3d}/{args.starts} | {t_o3d / args.starts:.2f} |")
    if args.json:
        json.dump({"scene": args.scene, "views": views, "voxel_mm": voxel, "gate_mm": gate, "sigma_mm": sigma,
                   "pairwise": table, "overlap": [min(overlaps), max(overlaps)],
                   "covariance_chi2": {m: float(np.mean(v)) for m, v in chi2.items()},
                   "global": {"fringe": ok_fringe, "open3d": ok_o3d, "starts": args.starts}}, open(args.json, "w"), indent=2)


if __name__ == "__main__":
    main()
