#!/usr/bin/env bash
# The `fringe` binary on the real capture slmaster-mono with the default options.
# Usage: cli_real_capture_test.sh FRINGE CONFIGURED_DATA_DIR
# The captures are read from $FRINGE_SHARED_DATA_DIR when it is set, else from the folder
# configured at build time. A missing capture is a skip (exit 77, which CTest reports as
# skipped), or a failure when FRINGE_REQUIRE_SHARED_DATA is set (as CI sets it).
set -u
fringe="$1"
data="${FRINGE_SHARED_DATA_DIR:-$2}"
capture="$data/slmaster-mono"
if [ ! -f "$capture/scan.json" ]; then
  msg="real capture missing: $capture (set FRINGE_SHARED_DATA_DIR to the folder that holds the captures; see the README, \"Real captures\"; FRINGE_REQUIRE_SHARED_DATA=1 makes this a failure)"
  if [ -n "${FRINGE_REQUIRE_SHARED_DATA:-}" ] && [ "${FRINGE_REQUIRE_SHARED_DATA}" != 0 ]; then
    echo "FAILED: $msg"
    echo "0 passed, 1 failed"
    exit 1
  fi
  echo "SKIPPED: $msg"
  exit 77
fi
source "$(dirname "$0")/../../tests/lib/check.sh"
check "real capture" "$fringe" -q reconstruct "$capture/scan.json" \
  -o "$work/real.ply" --report "$work/real.json"
check "real capture points" python3 -c "
import json,sys; r=json.load(open('$work/real.json')); print('real points', r['points'], r['depth'])
sys.exit(0 if r['points']>150000 and 650<r['depth']['mean_mm']<800 else 1)"
finish
