#!/usr/bin/python3
"""TSDF fusion of one 1280x1024 view: ours (bench/merge_tool.cc) against Open3D's Python
ScalableTSDFVolume.integrate on the same view written as a depth image, with the same voxel
size, truncation and block size, in the same process tree and at the same thread count.
Prints a markdown table of median timings and the accuracy of each mesh against the analytic
scene (a sphere in front of a tilted plane).

  /usr/bin/python3 bench/merge_peers.py --tool build/src/fringe/merge/merge_tool [--repeat 5] [--threads 1]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tool", default="build/src/fringe/merge/merge_tool")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1,
                        help="threads for both (0 = all); OpenMP for Open3D, oneTBB for ours")
    args = parser.parse_args()

    if args.threads > 0:
        # Before Open3D (and its OpenMP runtime) is loaded.
        os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import cv2
    import numpy as np
    import open3d as o3d

    with tempfile.TemporaryDirectory() as folder:
        ours = json.loads(subprocess.run(
            [args.tool, folder, str(args.repeat), str(args.threads)],
            check=True, capture_output=True, text=True).stdout)
        with open(os.path.join(folder, "scene.json")) as f:
            scene = json.load(f)
        depth = cv2.imread(os.path.join(folder, "depth.tiff"), cv2.IMREAD_UNCHANGED)
    assert depth is not None and depth.dtype == np.float32, "depth.tiff not read"

    intrinsic = o3d.camera.PinholeCameraIntrinsic(
        scene["width"], scene["height"], scene["fx"], scene["fy"], scene["cx"], scene["cy"])
    color = o3d.geometry.Image(np.zeros((scene["height"], scene["width"], 3), np.uint8))
    rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
        color, o3d.geometry.Image(depth), depth_scale=1.0, depth_trunc=1e9,
        convert_rgb_to_intensity=False)
    integrate_ms, extract_ms = [], []
    mesh = None
    for _ in range(args.repeat):
        volume = o3d.pipelines.integration.ScalableTSDFVolume(
            voxel_length=scene["voxel_mm"], sdf_trunc=scene["truncation_mm"],
            color_type=o3d.pipelines.integration.TSDFVolumeColorType.NoColor,
            volume_unit_resolution=16)
        start = time.perf_counter()
        volume.integrate(rgbd, intrinsic, np.eye(4))
        integrate_ms.append(1e3 * (time.perf_counter() - start))
        start = time.perf_counter()
        mesh = volume.extract_triangle_mesh()
        extract_ms.append(1e3 * (time.perf_counter() - start))
        del volume

    v = np.asarray(mesh.vertices)
    sphere = np.abs(np.linalg.norm(v - [0, 0, scene["sphere_z_mm"]], axis=1) - scene["radius_mm"])
    plane = np.abs(v[:, 2] - scene["plane_z_mm"] - scene["plane_slope"] * v[:, 0]) / np.hypot(
        1.0, scene["plane_slope"])
    error = np.minimum(sphere, plane)
    peer = {"integrate_ms": integrate_ms, "extract_ms": extract_ms,
            "vertices": len(v), "triangles": len(mesh.triangles),
            "rms_mm": float(np.sqrt(np.mean(error ** 2))), "max_mm": float(error.max())}

    threads = "all" if args.threads == 0 else str(args.threads)
    print(f"TSDF fusion of one {scene['width']}x{scene['height']} view, voxel "
          f"{scene['voxel_mm']:.3f} mm, truncation {scene['truncation_mm']:.3f} mm, "
          f"blocks of 16^3, {threads} thread(s), median of {args.repeat} runs")
    print()
    print("| implementation | integrate ms | extract ms | vertices | RMS error mm | max error mm |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, r in (("fringe MergeTsdf / TsdfVolume", ours),
                    ("Open3D ScalableTSDFVolume (Python)", peer)):
        print(f"| {name} | {statistics.median(r['integrate_ms']):.0f} | "
              f"{statistics.median(r['extract_ms']):.0f} | {r['vertices']} | "
              f"{r['rms_mm']:.5f} | {r['max_mm']:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
