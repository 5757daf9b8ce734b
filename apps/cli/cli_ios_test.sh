#!/usr/bin/env bash
# `fringe ios` as a clinician's software runs it: a session created for a patient, a segment of
# the upper and lower jaws scanned on the virtual probe (small camera), the session shown, the
# last patches removed, a repeated scan compared; a broken session and bad options giving one line
# and exit code 2.
set -u
fringe="$1"
py=/usr/bin/python3
source "$(dirname "$0")/../../tests/lib/check.sh"

check "help ios" bash -c "\"$fringe\" ios --help | grep -q 'remove-last'"
check "help ios scan" bash -c "\"$fringe\" ios scan --help | grep -q -- '--tracker-error'"

# The right molars and premolars (a quarter of the arch), occlusal and buccal passes, a
# 200-pixel camera.
s="$work/session"
quick=(--camera-width 200 --segment 0,0.25 --passes occlusal buccal --speed 20 --rate 10)
check "scan upper" "$fringe" -q ios scan --jaw upper --seed 3 --chart 1234 --name "Test Patient" \
  --teeth 16 --notes "check-up" "${quick[@]}" -o "$s"
for f in session.json upper/model.stl upper/model.ply upper/patches.json upper/report.json \
  upper/deviation.png upper/calibration.json truth/upper_truth.stl truth/upper_truth.json; do
  check "scan wrote $f" test -e "$s/$f"
done
# The laws: every patch registers; the stitched model lies on the true arch to a few noise
# σ (the small camera's patches are noisier than the default probe's); tooth 16 is measured.
check "scan report" "$py" -c "
import json,sys; r=json.load(open('$s/upper/report.json')); t=r['trueness']
print('patches', r['patches'], 'accepted', r['accepted'], 'trueness', t['summary'])
teeth = {x['fdi'] for x in t['teeth']}
ok = r['accepted'] >= 0.9 * r['patches'] and t['rms_um'] < 40 and 16 in teeth \
     and r['times']['median_patch_ms'] > 0
sys.exit(0 if ok else 1)"
check "session patient" "$py" -c "
import json,sys; s=json.load(open('$s/session.json'))
sys.exit(0 if s['patient']['chart_number']=='1234' and s['patient']['teeth']==[16] and 'upper' in s['jaws'] else 1)"
check "show" bash -c "\"$fringe\" ios show \"$s\" | grep -q 'Test Patient'"

# The lower jaw into the same session (no chart needed any more).
check "scan lower" "$fringe" -q ios scan --jaw lower --seed 3 "${quick[@]}" -o "$s"

# The same arch scanned again by another hand: precision between the two models.
check "scan again" "$fringe" -q ios scan --jaw upper --seed 3 --hand-seed 9 --chart 1234 "${quick[@]}" -o "$work/again"
check "precision" bash -c "\"$fringe\" -q ios precision \"$s\" \"$work/again\" --jaw upper --json > \"$work/precision.json\""
check "precision report" "$py" -c "
import json,sys; p=json.load(open('$work/precision.json'))
print('precision', p['mean_rms_um'], 'um')
sys.exit(0 if len(p['pairs']) == 1 and 0 < p['mean_rms_um'] < 40 else 1)"
check "precision of one" expect_error "precision needs at least 2 sessions" ios precision "$s"

# Remove the last two patches: two fewer accepted, the model fused again.
before=$("$py" -c "import json; print(json.load(open('$s/session.json'))['jaws']['upper']['accepted'])")
check "remove-last" "$fringe" -q ios remove-last "$s" --jaw upper --count 2
check "two fewer patches" "$py" -c "
import json,sys; s=json.load(open('$s/session.json'))
sys.exit(0 if s['jaws']['upper']['accepted'] == $before - 2 else 1)"

# Bad input: one line, exit code 2.
check "new session without chart" expect_error "a new session needs the patient's chart number (--chart)" \
  ios scan --jaw upper "${quick[@]}" -o "$work/new"
check "remove too many" expect_error "at least 10 must remain" ios remove-last "$s" --jaw upper --count 999
check "not a session" expect_error "not an ios session (no session.json)" ios show "$work"
mkdir -p "$work/broken" && echo "{not json" > "$work/broken/session.json"
check "broken session" expect_error "session.json: not JSON" ios show "$work/broken"
"$py" -c "
import json; s=json.load(open('$s/session.json')); s['jaws']={'upper': s['jaws']['upper']}
s['jaws']['upper']['model']='upper/gone.stl'; json.dump(s, open('$work/broken/session.json','w'))"
check "missing model" expect_error "jaws.upper.model:" ios show "$work/broken"
check "bad segment" expect_error "--segment: expected START,END" ios scan --chart 1 --segment x -o "$work/x"
check "bad tracker" expect_error "--tracker-error: expected DEG,MM" ios scan --chart 1 --tracker-error 1 -o "$work/x"
check "missing tooth" expect_error "missing: 19" ios scan --chart 1 --missing 19 "${quick[@]}" -o "$work/x"
finish
