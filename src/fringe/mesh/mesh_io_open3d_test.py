#!/usr/bin/python3
"""Reads the files mesh_io_sample_writer wrote with Open3D's own readers and checks them.

    /usr/bin/python3 mesh_io_open3d_test.py <folder>

The sample is computed here from the same closed form as in mesh_io_sample_writer.cc: a
20 x 20 vertex grid, vertex (row r, column c) at x = 2c - 19, y = 2r - 19,
z = 50 + 0.01 (x^2 + y^2) mm; unit normal (-0.02 x, -0.02 y, 1) / |.|; colour RGB
(12 r, 12 c, 200); uv ((c + 0.5) / 20, (r + 0.5) / 20) in the image convention (v downwards)
into a 20 x 20 texture whose pixel (r, c) has the vertex colour; triangles (a, a + 1, a + 21),
(a, a + 21, a + 20) per cell, a = 20 r + c. Exits 1 with a message on the first mismatch.
"""

import os
import sys

import numpy as np
import open3d as o3d

SIZE = 20

# The files hold float32: Open3D's doubles of them differ from the closed form computed in
# float64 by the float32 rounding, <= 2^-24 relative: 64 mm * 2^-24 ~ 4e-6 mm.
POSITION_TOL = 1e-5  # mm
NORMAL_TOL = 1e-6  # unit vectors, float32 rounding
# Facet normals are computed in float32 from the float32 corners: the 2 mm edges b - a between
# z ~ 60 mm carry up to ulp(64) / 2 ~ 3.8e-6 mm of rounding, ~2e-6 of the edge length.
FACET_NORMAL_TOL = 1e-5
UV_TOL = 1e-6  # float32 rounding of uvs in [0, 1]
COLOR_TOL = 1.0 / 255.0 + 1e-9  # Open3D stores colours as doubles in [0, 1]


def expected_sample():
    r, c = np.meshgrid(np.arange(SIZE), np.arange(SIZE), indexing="ij")
    r, c = r.ravel().astype(np.float64), c.ravel().astype(np.float64)
    x, y = 2 * c - 19, 2 * r - 19
    vertices = np.stack([x, y, 50 + 0.01 * (x * x + y * y)], axis=1)
    normals = np.stack([-0.02 * x, -0.02 * y, np.ones_like(x)], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    colors = np.stack([12 * r, 12 * c, np.full_like(r, 200)], axis=1)
    uvs = np.stack([(c + 0.5) / SIZE, (r + 0.5) / SIZE], axis=1)
    triangles = []
    for row in range(SIZE - 1):
        for col in range(SIZE - 1):
            a = row * SIZE + col
            triangles += [(a, a + 1, a + SIZE + 1), (a, a + SIZE + 1, a + SIZE)]
    texture = colors.reshape(SIZE, SIZE, 3).astype(np.uint8)  # RGB, row r = image row r
    return vertices, normals, colors / 255.0, uvs, np.array(triangles), texture


class Mismatch(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Mismatch(message)


def check_close(name, got, expected, tol):
    got = np.asarray(got)
    check(got.shape == expected.shape, f"{name}: shape {got.shape}, expected {expected.shape}")
    error = np.max(np.abs(got - expected)) if got.size else 0.0
    check(error <= tol, f"{name}: max error {error:.3g} > {tol:.3g}")


def check_ply(path, sample):
    vertices, normals, colors, _, triangles, _ = sample
    mesh = o3d.io.read_triangle_mesh(path)
    check(len(mesh.vertices) == len(vertices), f"{len(mesh.vertices)} vertices")
    check(np.array_equal(np.asarray(mesh.triangles), triangles), "triangles differ")
    check(mesh.has_vertex_normals(), "no vertex normals")
    check(mesh.has_vertex_colors(), "no vertex colours")
    check_close("vertices", mesh.vertices, vertices, POSITION_TOL)
    check_close("normals", mesh.vertex_normals, normals, NORMAL_TOL)
    check_close("colours", mesh.vertex_colors, colors, COLOR_TOL)
    cloud = o3d.io.read_point_cloud(path)
    check(cloud.has_normals() and cloud.has_colors(), "point cloud: no normals or colours")
    check_close("cloud points", cloud.points, vertices, POSITION_TOL)
    check_close("cloud normals", cloud.normals, normals, NORMAL_TOL)
    check_close("cloud colours", cloud.colors, colors, COLOR_TOL)


def check_obj(path, sample):
    vertices, normals, colors, uvs, triangles, texture = sample
    mesh = o3d.io.read_triangle_mesh(path)
    # Open3D numbers OBJ vertices in its own order: compare per triangle corner.
    check(len(mesh.vertices) == len(vertices), f"{len(mesh.vertices)} vertices")
    check(len(mesh.triangles) == len(triangles), f"{len(mesh.triangles)} triangles")
    check(mesh.has_vertex_normals(), "no vertex normals")
    check(mesh.has_vertex_colors(), "no vertex colours (v x y z r g b)")
    got = np.asarray(mesh.triangles)
    check_close("corner positions", np.asarray(mesh.vertices)[got], vertices[triangles],
                POSITION_TOL)
    check_close("corner normals", np.asarray(mesh.vertex_normals)[got], normals[triangles],
                NORMAL_TOL)
    check_close("corner colours", np.asarray(mesh.vertex_colors)[got], colors[triangles],
                COLOR_TOL)
    # Open3D keeps OBJ's uvs per triangle corner as the file has them (v upwards) ...
    check(mesh.has_triangle_uvs(), "no triangle uvs")
    corner_uvs = uvs[triangles.ravel()]
    corner_uvs[:, 1] = 1.0 - corner_uvs[:, 1]
    check_close("triangle uvs", mesh.triangle_uvs, corner_uvs, UV_TOL)
    # ... and flips the texture image instead (bottom row first, as OpenGL samples it).
    images = [np.asarray(t) for t in mesh.textures if not t.is_empty()]
    check(len(images) == 1, f"{len(images)} texture images, expected 1")
    ids = np.unique(np.asarray(mesh.triangle_material_ids))
    check(len(ids) == 1 and not mesh.textures[ids[0]].is_empty(),
          f"triangles use materials {ids}, expected the one textured material")
    check(np.array_equal(images[0], texture[::-1]), "texture image differs")


def stored_facet_normals(path, count):
    """The facet normals as the STL file stores them (Open3D 0.16 reads STL through Assimp,
    which drops them)."""
    with open(path, "rb") as f:
        data = f.read()
    if data.startswith(b"solid fringe"):
        lines = [line.split() for line in data.decode().splitlines()]
        return np.array([[float(v) for v in w[2:5]] for w in lines if w[:2] == ["facet", "normal"]])
    check(len(data) == 84 + 50 * count, f"binary STL of {len(data)} bytes")
    check(int.from_bytes(data[80:84], "little") == count, "binary STL triangle count")
    records = np.frombuffer(data[84:], dtype=np.dtype([("normal", "<f4", 3),
                                                       ("corners", "<f4", (3, 3)),
                                                       ("attribute", "<u2")]))
    return records["normal"].astype(np.float64)


def check_stl(path, sample):
    vertices, _, _, _, triangles, _ = sample
    mesh = o3d.io.read_triangle_mesh(path)
    # Open3D may or may not weld STL corners: compare the triangles' corner positions.
    check(len(mesh.triangles) == len(triangles), f"{len(mesh.triangles)} triangles")
    got = np.asarray(mesh.vertices)[np.asarray(mesh.triangles)]
    check_close("triangle corners", got, vertices[triangles], POSITION_TOL)
    lo, hi = np.asarray(mesh.vertices).min(axis=0), np.asarray(mesh.vertices).max(axis=0)
    check_close("bounds", np.stack([lo, hi]), np.stack([vertices.min(0), vertices.max(0)]),
                POSITION_TOL)
    # The facet normals: unit (b - a) x (c - a).
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    check_close("facet normals", stored_facet_normals(path, len(triangles)), face,
                FACET_NORMAL_TOL)


def main():
    if len(sys.argv) != 2:
        print(f"usage: {sys.argv[0]} <folder written by mesh_io_sample_writer>", file=sys.stderr)
        return 2
    folder = sys.argv[1]
    sample = expected_sample()
    checks = [("sample_binary.ply", check_ply), ("sample_ascii.ply", check_ply),
              ("sample.obj", check_obj), ("sample_binary.stl", check_stl),
              ("sample_ascii.stl", check_stl)]
    failed = 0
    for name, run in checks:
        path = os.path.join(folder, name)
        try:
            if not os.path.isfile(path):
                raise Mismatch("missing")
            run(path, sample)
            print(f"ok    {name}")
        except Mismatch as e:
            print(f"FAIL  {name}: {e}", file=sys.stderr)
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
