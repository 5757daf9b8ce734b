#!/usr/bin/env bash
# End-to-end checks of the `fringe` binary as a user runs it: help, a small virtual scan
# through simulate -> reconstruct -> evaluate, a reference-plane scanner, and bad input giving
# one clear line and exit code 2. The real capture has its own script, cli_real_capture_test.sh.
set -u
fringe="$1"
source "$(dirname "$0")/../../tests/lib/check.sh"

for sub in patterns simulate reconstruct mesh register evaluate demo calibrate calibrate-reference-plane methods; do
  check "help $sub" bash -c "\"$fringe\" $sub --help | grep -q Usage"
done

# Patterns: PNGs and a template naming the captures.
check "patterns" "$fringe" patterns --periods 1,8,64 --steps 4 --gray complementary \
  --width 320 --height 200 -o "$work/patterns"
check "patterns count" test "$(ls "$work"/patterns/pattern_*.png | wc -l)" -eq 19
check "patterns template" grep -q '"capture_000.png"' "$work/patterns/scan.json"

# A small virtual scan end to end.
check "simulate" "$fringe" -q simulate --scene demo --camera-width 320 --periods 1,8,64 \
  --steps 4 --noise 1 -o "$work/sim"
check "reconstruct" "$fringe" -q reconstruct "$work/sim/scan.json" -o "$work/cloud.ply" \
  --xyz-map "$work/xyz.tiff" --report "$work/report.json"
check "ply header" bash -c "head -c 200 \"$work/cloud.ply\" | grep -q 'format binary_little_endian 1.0'"
check "report points" python3 -c "
import json,sys; r=json.load(open('$work/report.json')); sys.exit(0 if r['points']>10000 else 1)"
check "evaluate" "$fringe" -q evaluate "$work/xyz.tiff" --truth "$work/sim/truth" \
  --report "$work/eval.json"
check "evaluate ply" "$fringe" -q evaluate "$work/cloud.ply" --truth "$work/sim/truth" \
  --report "$work/eval_ply.json"
check "evaluation figures" python3 -c "
import json,sys
for f in ('$work/eval.json', '$work/eval_ply.json'):
    r=json.load(open(f))
    ok = r['completeness']>0.98 and r['gross_outliers']==0 and r['rms_over_predicted']<1.2
    print(f, r['completeness'], r['gross_outliers'], r['rms_over_predicted'])
    if not ok: sys.exit(1)"
# The method tables: every phase and spatial method listed; one taken from the table alone
# (6-step) reconstructs a 6-step scan at the noise law.
check "methods" python3 -c "
import json,subprocess,sys
t=json.loads(subprocess.run(['$fringe','methods','--json'],capture_output=True,check=True).stdout)
names=[m['name'] for m in t['phase_methods']]
sys.exit(0 if {'auto','least-squares','6-step','ftp-orthogonal'} <= set(names) and len(t['spatial_methods'])>=8 else 1)"
check "simulate 6-step" "$fringe" -q simulate --scene demo --camera-width 320 --periods 1,8,64 \
  --steps 6 --noise 1 -o "$work/sim6"
check "reconstruct 6-step" "$fringe" -q reconstruct "$work/sim6/scan.json" -o "$work/six.ply" \
  --xyz-map "$work/six.tiff" --phase-method 6-step --report "$work/six.json"
check "6-step method" grep -q '"6-step' "$work/six.json"
check "evaluate 6-step" "$fringe" -q evaluate "$work/six.tiff" --truth "$work/sim6/truth" \
  --report "$work/eval6.json"
check "6-step figures" python3 -c "
import json,sys
r=json.load(open('$work/eval6.json'))
print('6-step', r['completeness'], r['gross_outliers'], r['rms_over_predicted'])
sys.exit(0 if r['completeness']>0.98 and r['gross_outliers']==0 and r['rms_over_predicted']<1.2 else 1)"
check "ascii ply" "$fringe" -q reconstruct "$work/sim/scan.json" -o "$work/ascii.ply" --ascii
check "ascii header" bash -c "head -c 100 \"$work/ascii.ply\" | grep -q 'format ascii 1.0'"

# A reference-plane scanner (the half-sphere under a telecentric projector): planes at known
# heights from its scene JSON, the phase-height calibration, then the object against its truth.
rp="$work/rp"
check "rp simulate template" "$fringe" -q simulate --scene half-sphere-collimated -o "$rp/template"
check "rp scenes" python3 - "$rp" <<'PY'
import json, sys
root = sys.argv[1]
scene = json.load(open(root + "/template/scene.json"))
# Continuous fringes as in the paper (no projector-pixel staircase; blur needs the pixel grid).
scene["projector"]["sampling"] = "analytic"
scene["projector"]["blur_px"] = 0.0
json.dump(scene, open(f"{root}/object.json", "w"))
plane = [o for o in scene["objects"] if o["kind"] == "plane"][0]
for name, h in [("ref", 0.0), ("h1", 1.0), ("h2", 2.0), ("h4", 4.5)]:
    p = dict(plane)
    p["center"] = [0.0, 0.0, 200.0 - h]  # the reference plane is at camera depth 200 mm
    s = dict(scene)
    s["objects"] = [p]
    json.dump(s, open(f"{root}/{name}.json", "w"))
cal = json.load(open(root + "/template/calibration.json"))
R = cal["R"]
# The light travels along the projector's +z axis (R^T e_z = third row of R), in the plane
# frame (x, -y, -z); f0 = periods * m_x * R[0][0] / W_p on the plane.
geo = {"format": "fringe-calibration/1", "units": "mm", "model": "reference-plane",
       "camera": cal["camera"],
       "reference_plane": {"R": [[1, 0, 0], [0, -1, 0], [0, 0, -1]], "camera_center": [0, 0, 200],
                           "illumination": "collimated",
                           "light_direction": [R[2][0], -R[2][1], -R[2][2]],
                           "fringe_frequency_per_mm":
                               64 * cal["projector"]["K"][0][0] * R[0][0] / cal["projector"]["width"]}}
json.dump(geo, open(root + "/rig.json", "w"), indent=1)
PY
for n in object ref h1 h2 h4; do
  check "rp simulate $n" "$fringe" -q simulate --scene "$rp/$n.json" -o "$rp/$n"
done
check "rp calibrate" "$fringe" -q calibrate-reference-plane --geometry "$rp/rig.json" \
  --reference "$rp/ref/scan.json" --plane 1:"$rp/h1/scan.json" --plane 2:"$rp/h2/scan.json" \
  --plane 4.5:"$rp/h4/scan.json" --method quadratic -o "$rp/cal.json"
check "rp maps" test -f "$rp/cal_phase_height_a.tiff" -a -f "$rp/cal_reference_phase.tiff"
check "rp reconstruct" "$fringe" -q reconstruct "$rp/object/scan.json" --calibration "$rp/cal.json" \
  -o "$rp/cloud.ply" --xyz-map "$rp/xyz.tiff" --report "$rp/rec.json"
check "rp evaluate" "$fringe" -q evaluate "$rp/xyz.tiff" --truth "$rp/object/truth" --report "$rp/eval.json"
# Target (DESIGN §4, intraoral paper): RMS 0.001-0.003 mm on the half-sphere; the band around
# the camera ray parallel to the light (~14 % of the field) is not measured.
check "rp accuracy" python3 -c "
import json,sys
r=json.load(open('$rp/eval.json')); print('reference-plane rms', r['rms_mm'], 'completeness', r['completeness'])
sys.exit(0 if r['rms_mm'] < 0.003 and r['completeness'] > 0.85 else 1)"
check "rp polynomial carrier" "$fringe" -q reconstruct "$rp/object/scan.json" \
  --calibration "$rp/cal.json" --carrier polynomial -o "$rp/cloud_ppmp.ply"
check "rp bad plane" expect_error "--plane" calibrate-reference-plane --geometry "$rp/rig.json" \
  --reference "$rp/ref/scan.json" --plane one:"$rp/h1/scan.json" -o "$rp/x.json"
check "rp too few planes" expect_error "at least 3" calibrate-reference-plane \
  --geometry "$rp/rig.json" --reference "$rp/ref/scan.json" --plane 1:"$rp/h1/scan.json" \
  --method quadratic -o "$rp/x.json"
check "rp wrong geometry" expect_error "model" calibrate-reference-plane \
  --geometry "$rp/template/calibration.json" --reference "$rp/ref/scan.json" \
  --plane 1:"$rp/h1/scan.json" -o "$rp/x.json"

# Bad input: one line, exit code 2, naming what is wrong.
echo '{"format": "fringe-scan/1", "images": []' > "$work/broken.json"
check "syntax error" expect_error "broken.json" reconstruct "$work/broken.json" -o "$work/x.ply"
sed 's/"sinusoid"/"dots"/' "$work/sim/scan.json" > "$work/sim/unknown.json"
check "unknown kind" expect_error "unknown" reconstruct "$work/sim/unknown.json" -o "$work/x.ply"
check "bad periods" expect_error "--periods" simulate --periods 1,x -o "$work/y"
check "unknown scene" expect_error "scene" simulate --scene nosuchscene -o "$work/y"

finish
