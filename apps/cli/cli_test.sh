#!/usr/bin/env bash
# End-to-end checks of the `fringe` binary as a user runs it: help, a small virtual scan
# through simulate -> reconstruct -> evaluate, the real capture, and bad input giving one
# clear line and exit code 2.
set -u
fringe="$1"
data="$2"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
passed=0
failed=0
check() {  # check NAME COMMAND...
  local name="$1"
  shift
  if "$@"; then passed=$((passed + 1)); else failed=$((failed + 1)); echo "FAILED: $name"; fi
}
expect_error() {  # expect_error "message substring" ARGS...
  local want="$1"
  shift
  local err rc
  err=$("$fringe" -q "$@" 2>&1 >/dev/null)
  rc=$?
  [ "$rc" -eq 2 ] || { echo "exit $rc (expected 2) for: $*"; return 1; }
  [ "$(printf '%s\n' "$err" | wc -l)" -eq 1 ] || { echo "more than one line: $err"; return 1; }
  printf '%s' "$err" | grep -qF -- "$want" || { echo "message \"$err\" lacks \"$want\""; return 1; }
}

for sub in patterns simulate reconstruct evaluate demo; do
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
check "ascii ply" "$fringe" -q reconstruct "$work/sim/scan.json" -o "$work/ascii.ply" --ascii
check "ascii header" bash -c "head -c 100 \"$work/ascii.ply\" | grep -q 'format ascii 1.0'"

# The real capture reconstructs with the default options.
if [ -f "$data/slmaster-mono/scan.json" ]; then
  check "real capture" "$fringe" -q reconstruct "$data/slmaster-mono/scan.json" \
    -o "$work/real.ply" --report "$work/real.json"
  check "real capture points" python3 -c "
import json,sys; r=json.load(open('$work/real.json')); print('real points', r['points'], r['depth'])
sys.exit(0 if r['points']>150000 and 650<r['depth']['mean_mm']<800 else 1)"
else
  echo "FAILED: real capture missing at $data/slmaster-mono"; failed=$((failed + 1))
fi

# Bad input: one line, exit code 2, naming what is wrong.
echo '{"format": "fringe-scan/1", "images": []' > "$work/broken.json"
check "syntax error" expect_error "broken.json" reconstruct "$work/broken.json" -o "$work/x.ply"
sed 's/"sinusoid"/"dots"/' "$work/sim/scan.json" > "$work/sim/unknown.json"
check "unknown kind" expect_error "unknown" reconstruct "$work/sim/unknown.json" -o "$work/x.ply"
check "bad periods" expect_error "--periods" simulate --periods 1,x -o "$work/y"
check "unknown scene" expect_error "scene" simulate --scene nosuchscene -o "$work/y"

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
