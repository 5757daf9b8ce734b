#!/usr/bin/env bash
# `fringe mesh` and `fringe reconstruct --mesh` as a user runs them: a small virtual scan
# meshed, filtered, decimated, textured, sectioned and Poisson-closed; every file read back
# with Open3D's Python (Debian's python3-open3d); bad input giving one line and exit code 2.
set -u
fringe="$1"
py=/usr/bin/python3
source "$(dirname "$0")/../../tests/lib/check.sh"
o3d_mesh() {  # o3d_mesh FILE MIN_TRIANGLES MAX_TRIANGLES: Open3D reads FILE with that many
  "$py" - "$@" <<'PY'
import sys, numpy as np, open3d as o3d
path, lo, hi = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
m = o3d.io.read_triangle_mesh(path)
n = len(m.triangles)
v = np.asarray(m.vertices)
print(path, "vertices", len(v), "triangles", n)
ok = lo <= n <= hi and len(v) > 0 and np.isfinite(v).all()
sys.exit(0 if ok else 1)
PY
}

check "help mesh" bash -c "\"$fringe\" mesh --help | grep -q -- '--decimate'"
check "help register" bash -c "\"$fringe\" register --help | grep -q -- '--landmarks'"
check "help example" bash -c "\"$fringe\" mesh --help | grep -q 'quadric:triangles='"

check "simulate" "$fringe" -q simulate --scene demo --camera-width 320 --periods 1,8,64 \
  --steps 4 --noise 1 --flats -o "$work/sim"
check "reconstruct --mesh" "$fringe" -q reconstruct "$work/sim/scan.json" --mesh "$work/scan.ply" \
  --xyz-map "$work/xyz.tiff" --report "$work/rec.json"
check "reconstruct mesh report" "$py" -c "
import json,sys; r=json.load(open('$work/rec.json')); m=r['mesh']['output']
print('reconstruct --mesh', m['vertices'], m['triangles']); sys.exit(0 if m['triangles'] > 100000 else 1)"
check "open3d reads scan.ply" o3d_mesh "$work/scan.ply" 100000 1000000

# The issue's example chain, on the XYZ map.
check "mesh chain" "$fringe" -q mesh "$work/xyz.tiff" -o "$work/tooth.stl" \
  --outliers statistical:k=20,std=2 --smooth taubin:iterations=10 \
  --decimate quadric:triangles=20000 --report "$work/chain.json"
check "chain order" "$py" -c "
import json,sys; r=json.load(open('$work/chain.json'))
steps=[s['step'] for s in r['steps']]; print(steps)
sys.exit(0 if steps==['outliers','triangulate','smooth','decimate'] and r['output']['triangles']<=20000 else 1)"
check "open3d reads stl" o3d_mesh "$work/tooth.stl" 15000 20000

# Textured OBJ (texture from the flat capture), ASCII PLY with a section, Poisson from a cloud.
flat="$work/sim/img_013.png"  # the last image: the full-white flat (--flats)
check "textured obj" "$fringe" -q mesh "$work/xyz.tiff" --texture "$flat" -o "$work/tex/scan.obj" \
  --smooth depth-median:radius=1 --components min_triangles=100
check "obj files" test -f "$work/tex/scan.mtl" -a -f "$work/tex/scan.png"
check "open3d reads obj" "$py" -c "
import sys, numpy as np, open3d as o3d
m=o3d.io.read_triangle_mesh('$work/tex/scan.obj')
images=[t for t in m.textures if not t.is_empty()]  # Open3D adds an empty one for material -1
print('obj', len(m.triangles), 'uvs', len(m.triangle_uvs), 'texture images', len(images))
sys.exit(0 if len(m.triangles)>50000 and len(m.triangle_uvs)==3*len(m.triangles) and len(images)==1 else 1)"
check "section" "$fringe" -q mesh "$work/scan.ply" -o "$work/sec.ply" --ascii --section y=0
check "section files" test -s "$work/sec_section_1.csv" -a -s "$work/sec_section_1.svg"
check "ascii ply" bash -c "head -c 100 \"$work/sec.ply\" | grep -q 'format ascii 1.0'"
check "cloud" "$fringe" -q mesh "$work/xyz.tiff" --cloud -o "$work/cloud.ply"
check "poisson" "$fringe" -q mesh "$work/cloud.ply" -o "$work/poisson.ply" \
  --outliers radius:radius=2,neighbours=6 --poisson depth=7,trim=0.05 --report "$work/poisson.json"
check "open3d reads poisson" o3d_mesh "$work/poisson.ply" 1000 10000000
check "subdivide + fill holes + transform" "$fringe" -q mesh "$work/scan.ply" -o "$work/sub.ply" \
  --decimate ratio=0.1 --fill-holes perimeter=5 --subdivide midpoint --transform rx=180,tz=10 \
  --components largest --report "$work/sub.json"
check "largest component" "$py" -c "
import json,sys; r=json.load(open('$work/sub.json')); c=[s for s in r['steps'] if s['step']=='components'][0]['details']
print('components', c); sys.exit(0 if c['components']>=1 and c['removed_components']==c['components']-1 else 1)"

# Registration: a view moved by a known pose is registered back onto the original.
check "moved view" "$fringe" -q mesh "$work/scan.ply" -o "$work/moved.ply" --transform rz=3,tx=1.5,ty=-0.5
check "register" "$fringe" -q register "$work/moved.ply" "$work/scan.ply" -o "$work/pose.json" \
  --max-distance 3
check "register pose" "$py" -c "
import json, math, sys, numpy as np
p = json.load(open('$work/pose.json')); m = np.array(p['target_from_source'])
a = math.radians(3); moved = np.array([[math.cos(a), -math.sin(a), 0, 1.5], [math.sin(a), math.cos(a), 0, -0.5], [0, 0, 1, 0], [0, 0, 0, 1]])
err = np.abs(m @ moved - np.eye(4)).max(); print('pose error', err, 'fitness', p['fitness'], 'reliable', p['reliable'])
sys.exit(0 if err < 1e-4 and p['reliable'] else 1)"
check "turned view" "$fringe" -q mesh "$work/scan.ply" -o "$work/turned.ply" --transform rx=40,ry=-120,rz=75,tx=30,ty=-20,tz=15
check "register --global" "$fringe" -q register "$work/turned.ply" "$work/scan.ply" -o "$work/gpose.json" \
  --global --voxel 2
check "global pose" "$py" -c "
import json, math, sys, numpy as np
def rot(axis, deg):
    a = math.radians(deg); c, s = math.cos(a), math.sin(a)
    return {'x': np.array([[1,0,0],[0,c,-s],[0,s,c]]), 'y': np.array([[c,0,s],[0,1,0],[-s,0,c]]), 'z': np.array([[c,-s,0],[s,c,0],[0,0,1]])}[axis]
m = np.eye(4); m[:3,:3] = rot('z',75) @ rot('y',-120) @ rot('x',40); m[:3,3] = [30,-20,15]
p = json.load(open('$work/gpose.json')); err = np.abs(np.array(p['target_from_source']) @ m - np.eye(4)).max()
print('global pose error', err, 'fitness', p['fitness']); sys.exit(0 if err < 1e-3 else 1)"
printf 'sx,sy,sz,tx,ty,tz\n0,0,0,0,0,0\n1,1,1,1,1,1\n2,2,2,2,2,2\n' > "$work/line.csv"
check "collinear landmarks" expect_error 'collinear' register "$work/moved.ply" "$work/scan.ply" \
  -o "$work/x.json" --landmarks "$work/line.csv"
check "no overlap" expect_error 'no overlap' register "$work/moved.ply" "$work/scan.ply" \
  -o "$work/x.json" --max-distance 0.001

# Bad input: one line naming the file or the step.
check "unknown method" expect_error '--smooth gauss: unknown smoothing method "gauss"' mesh "$work/xyz.tiff" \
  -o "$work/x.ply" --smooth gauss
check "unknown parameter" expect_error 'unknown parameter "iters"' mesh "$work/xyz.tiff" \
  -o "$work/x.ply" --smooth taubin:iters=3
check "bad number" expect_error 'k=abc is not a finite number' mesh "$work/xyz.tiff" \
  -o "$work/x.ply" --outliers statistical:k=abc
check "depth filter on a mesh" expect_error 'no longer one' mesh "$work/scan.ply" \
  -o "$work/x.ply" --smooth depth-median
check "stl of a cloud" expect_error 'STL holds triangles' mesh "$work/xyz.tiff" --cloud \
  -o "$work/x.stl"
check "unknown output" expect_error 'unknown mesh format' mesh "$work/xyz.tiff" -o "$work/x.xyz"
head -c 3000 "$work/scan.ply" > "$work/truncated.ply"
check "truncated ply" expect_error 'truncated.ply' mesh "$work/truncated.ply" -o "$work/x.ply"
check "no output" expect_error 'nothing to write' reconstruct "$work/sim/scan.json"

finish
