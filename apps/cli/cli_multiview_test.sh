#!/usr/bin/env bash
# `fringe scan-360` and `fringe merge` as a user runs them: a small turntable scan of the
# closed molar taken, registered, merged and compared with the truth; the views merged again
# from their scan folders and from their XYZ maps; bad input giving one line and exit code 2.
set -u
fringe="$1"
py=/usr/bin/python3
source "$(dirname "$0")/../../tests/lib/check.sh"

check "help scan-360" bash -c "\"$fringe\" scan-360 --help | grep -q -- '--angle-error'"
check "help merge" bash -c "\"$fringe\" merge --help | grep -q -- '--poses'"

# 6 views 60° apart, 1° angle error, a 320-pixel camera: about 20 s.
s="$work/s360"
check "scan-360" "$fringe" -q scan-360 --scene tooth-360 --views 6 --camera-width 320 -o "$s"
for f in model.ply truth.ply poses.json truth_poses.json deviation.png report.json \
  view_000/scan.json view_000/pose.json view_000/xyz.tiff view_005/truth; do
  check "scan-360 wrote $f" test -e "$s/$f"
done
# The laws: registration removes the turntable's angle errors (to well under a tenth); the
# merged model is no noisier than one view's predicted noise (TSDF averages overlapping
# views); it covers the turning object all round (not its underside: > 90 %).
check "scan-360 report" "$py" -c "
import json,sys; r=json.load(open('$s/report.json')); p=r['poses']; a=r['accuracy']
print('pose error', p['worst_nominal_error_mm'], '->', p['worst_error_mm'], 'mm; model rms',
      a['model_to_truth']['rms_mm'], 'single-view sigma', a['single_view_predicted_sigma_mm'],
      'coverage', a['coverage'])
ok = p['worst_error_mm'] < 0.1 * p['worst_nominal_error_mm'] \
     and a['model_to_truth']['rms_mm'] <= a['single_view_predicted_sigma_mm'] \
     and a['coverage'] > 0.9 and len(r['registration']['edges']) >= 6
sys.exit(0 if ok else 1)"
check "open3d reads the model" "$py" -c "
import sys, open3d as o3d
m=o3d.io.read_triangle_mesh('$s/model.ply'); print('model', len(m.triangles))
sys.exit(0 if len(m.triangles) > 10000 else 1)"

# A free scanner pose list instead of the turntable: the first 4 true poses, reported 0.5° and
# 0.05 mm off; registration takes them back under a tenth.
"$py" -c "
import json; p=json.load(open('$s/truth_poses.json')); p['views']=p['views'][:4]
json.dump(p, open('$work/scanner.json', 'w'))"
check "scan-360 scanner poses" "$fringe" -q scan-360 --scene tooth-360 --scanner-poses \
  "$work/scanner.json" --pose-error 0.5 --pose-error-mm 0.05 --camera-width 320 -o "$work/free"
check "scanner poses report" "$py" -c "
import json,sys; p=json.load(open('$work/free/report.json'))['poses']
print('scanner poses', p['worst_nominal_error_mm'], '->', p['worst_error_mm'])
sys.exit(0 if p['worst_error_mm'] < 0.1 * p['worst_nominal_error_mm'] else 1)"

# The same views merged by the merge command: from the scan folders with the registered poses
# kept, and from the XYZ maps with the true poses by Poisson.
check "merge scans" "$fringe" -q merge "$s"/view_00{0,1,2,3,4,5} --poses "$s/poses.json" \
  --no-register -o "$work/merged.ply" --report "$work/merge.json"
check "merge report" "$py" -c "
import json,sys; r=json.load(open('$work/merge.json')); print(r['merge']['summary'])
sys.exit(0 if r['views']==6 and r['model']['triangles']>10000 else 1)"
check "merge xyz maps" "$fringe" -q merge "$s"/view_00{0,1,2,3,4,5}/xyz.tiff --calibration \
  "$s/view_000/calibration.json" --poses "$s/truth_poses.json" --method poisson --no-register \
  -o "$work/poisson.stl"
check "poisson model" test -s "$work/poisson.stl"
check "merge registers" "$fringe" -q merge "$s"/view_00{0,1,2,3,4,5}/scan.json --poses \
  "$s/truth_poses.json" -o "$work/registered.obj" --poses-out "$work/reg_poses.json"
check "registered poses" test -s "$work/reg_poses.json"

# Bad input.
check "xyz without calibration" expect_error "is an XYZ map: give --calibration" \
  merge "$s/view_000/xyz.tiff" "$s/view_001/xyz.tiff" -o "$work/x.ply"
check "pose count" expect_error "has 6 poses for 2 views" \
  merge "$s/view_000" "$s/view_001" --poses "$s/poses.json" -o "$work/x.ply"
"$fringe" -q simulate --scene demo --camera-width 320 -o "$work/demo" >/dev/null
check "different scanners" expect_error "come from different scanners" \
  merge "$s/view_000" "$work/demo" -o "$work/x.ply"
check "no register without poses" expect_error "--no-register needs --poses" \
  merge "$s/view_000" "$s/view_001" --no-register -o "$work/x.ply"
# Opposite sides of the molar at their true poses: they barely touch, so the registration of
# the pair is refused, not returned.
"$py" -c "
import json; p=json.load(open('$s/truth_poses.json')); p['views']=[p['views'][0], p['views'][3]]
json.dump(p, open('$work/opposite.json', 'w'))"
check "no overlap" expect_error "multiview: views 1 and 0:" \
  merge "$s/view_000" "$s/view_003" --poses "$work/opposite.json" -o "$work/x.ply"
"$py" -c "
import numpy as np, cv2
cv2.imwrite('$work/empty.tiff', np.full((240, 320, 3), np.nan, np.float32),
            [cv2.IMWRITE_TIFF_COMPRESSION, 1])  # uncompressed: the default codec turns NaN into 0"
check "empty view" expect_error "has no valid points" \
  merge "$work/empty.tiff" "$s/view_000/xyz.tiff" --calibration "$s/view_000/calibration.json" \
  -o "$work/x.ply"
check "bad poses file" expect_error "expected {\"format\": \"fringe-poses/1\"" \
  merge "$s/view_000" "$s/view_001" --poses "$s/view_000/pose.json" -o "$work/x.ply"
finish
