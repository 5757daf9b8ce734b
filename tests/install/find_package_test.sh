#!/usr/bin/env bash
# Usage: find_package_test.sh BUILD_DIR CONSUMER_SOURCE_DIR CMAKE
set -u
build="$1"
consumer="$2"
cmake="$3"
source "$(dirname "$0")/../lib/check.sh"
check "install" "$cmake" --install "$build" --prefix "$work/prefix"
check "engine headers" test -f "$work/prefix/include/fringe/pipeline/reconstruct.h" \
  -a -f "$work/prefix/include/fringe/decode/decoder.h"
# Internal headers, test utilities and reference paths stay in the source tree.
leaked=$(find "$work/prefix/include" -name '*_internal.h' -o -name '*_reference.h' \
  -o -name 'test_util.h' -o -name '*_test*')
check "no internal headers" test -z "$leaked"
[ -z "$leaked" ] || echo "installed: $leaked"
check "configure" "$cmake" -S "$consumer" -B "$work/consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix"
check "build" "$cmake" --build "$work/consumer" -j2
check "run" "$work/consumer/fringe_consumer"
# The engine links no simulator: neither Embree nor Assimp is needed by the binary.
needed=$(readelf -d "$work/consumer/fringe_consumer" 2>/dev/null | grep NEEDED)
check "readelf" test -n "$needed"
check "no embree, assimp or open3d" bash -c "! printf '%s\n' \"$needed\" | grep -Eiq 'embree|assimp|open3d'"
finish
