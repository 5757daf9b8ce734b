#!/usr/bin/env bash
# `fringe acceptance` as a user runs it: a small VDI/VDE 2634-2 test (a resampled camera, a
# few positions) writing its report folder; the JSON's figures and verdicts read back; MPEs
# that pass and fail (exit codes 0 and 1); bad input giving one line and exit code 2.
set -u
fringe="$1"
py=/usr/bin/python3
source "$(dirname "$0")/../../tests/lib/check.sh"

check "help acceptance" bash -c "\"$fringe\" acceptance --help | grep -q -- '--mpe-sd'"

small=(--camera-width 320 --positions 2 --ball-bar-positions 1 --plane-positions 1)
check "acceptance passes generous MPEs" "$fringe" -q acceptance --scanner vdi-sphere \
  -o "$work/report" "${small[@]}" --mpe-pf 0.5 --mpe-ps 0.2 --mpe-sd 0.1+L/1000 --mpe-f 1
for f in acceptance.json acceptance.html volume_sphere.png volume_ball-bar.png volume_plane.png \
  figure_P_S.png figure_P_F.png figure_SD.png figure_F.png residuals_worst_sphere.png; do
  check "report has $f" test -s "$work/report/$f"
done
check "json figures" "$py" -c "
import json, math, sys
r = json.load(open('$work/report/acceptance.json'))
s = r['summary']; print(s)
kinds = [p['kind'] for p in r['positions']]
ok = r['format'] == 'fringe-acceptance/1' and kinds == ['sphere', 'sphere', 'ball-bar', 'plane']
for key in ('max_abs_P_S_mm', 'max_P_F_mm', 'max_abs_SD_mm', 'max_F_mm'):
    ok = ok and isinstance(s[key], float) and 0 <= s[key] < 0.5
ok = ok and s['verdict'] == 'pass' and r['mpe_mm']['SD'] == {'a': 0.1, 'K': 1000.0}
ok = ok and r['volume']['diagonal_mm'] > 150 and all(p['measured']['points'] > 100 for p in r['positions'])
sys.exit(0 if ok else 1)"
check "html names the verdict" grep -q "verdict: <b>pass</b>" "$work/report/acceptance.html"

# An MPE the rig cannot meet: the report is written and the exit code is 1.
"$fringe" -q acceptance --scanner vdi-sphere -o "$work/tight" --camera-width 320 --positions 1 \
  --ball-bar-positions 0 --plane-positions 0 --mpe-pf 0.000001 > "$work/tight.txt"
check "failing MPE exits 1" test $? -eq 1
check "failing MPE says FAIL" grep -q "verdict: FAIL" "$work/tight.txt"
check "failing json" grep -q '"verdict": "fail"' "$work/tight/acceptance.json"

# MPEs from the rig file, and a calibration file as the rig.
"$fringe" -q simulate --scene vdi-sphere --camera-width 64 -o "$work/sim" > /dev/null
check "rig file with mpe_mm" "$py" -c "
import json; s = json.load(open('$work/sim/scene.json')); s['mpe_mm'] = {'P_F': 0.5, 'P_S': '0.2'}
json.dump(s, open('$work/rig.json', 'w'))"
check "acceptance on a rig file" "$fringe" -q acceptance --scanner "$work/rig.json" \
  -o "$work/rig" --camera-width 320 --positions 1 --ball-bar-positions 0 --plane-positions 0 \
  --no-pictures
check "rig file mpe used" "$py" -c "
import json, sys; r = json.load(open('$work/rig/acceptance.json'))
sys.exit(0 if r['mpe_mm']['P_F'] == 0.5 and r['summary']['verdict'] == 'pass' else 1)"

# Part 3: one sphere and one ball bar, each scanned from 3 poses around it and fused by TSDF.
check "merged views" "$fringe" -q acceptance --scanner vdi-sphere -o "$work/p3" --camera-width 320 \
  --positions 1 --ball-bar-positions 1 --plane-positions 0 --merged-views 3 --no-pictures \
  --mpe-ps 0.2 --mpe-sd 0.1
check "part3 figures" "$py" -c "
import json, sys
r = json.load(open('$work/p3/acceptance.json')); p3 = r['part3']
print(p3['summary'], [p['measured']['points'] for p in p3['positions']])
kinds = [p['kind'] for p in p3['positions']]
ok = p3['guideline'].startswith('VDI/VDE 2634-3') and kinds == ['sphere', 'ball-bar']
ok = ok and p3['views_per_position'] == 3 and p3['summary']['verdict'] == 'pass'
ok = ok and abs(p3['summary']['max_abs_P_S_mm']) < 0.2 and abs(p3['summary']['max_abs_SD_mm']) < 0.1
sys.exit(0 if ok else 1)"
check "html part 3" grep -q "Part 3: merged views" "$work/p3/acceptance.html"
check "bad merged views" expect_error 'merged_views must be 0 (Part 2 only) or >= 2, got 1' \
  acceptance --scanner vdi-sphere -o "$work/x" --camera-width 320 --positions 1 \
  --ball-bar-positions 0 --plane-positions 0 --merged-views 1

check "bad mpe" expect_error '--mpe-sd: expected A or A+L/K with A >= 0 and K > 0 (mm), got "abc"' \
  acceptance --scanner vdi-sphere -o "$work/x" --mpe-sd abc
check "zero positions" expect_error \
  'sphere_positions, ball_bar_positions, plane_positions: all 0, at least one position is needed' \
  acceptance --scanner vdi-sphere -o "$work/x" --positions 0 --ball-bar-positions 0 \
  --plane-positions 0
check "unknown scanner" expect_error 'neither a built-in scene nor an existing rig file' \
  acceptance --scanner no-such-rig -o "$work/x"
check "empty volume" expect_error "measuring volume is empty" \
  acceptance --scanner vdi-sphere -o "$work/x" --near 100 --far 110
finish
