#!/usr/bin/env bash
# Runs every kernel benchmark and the end-to-end peer comparison; prints Markdown-ready
# output. Usage: bench/run_benchmarks.sh [BUILD_DIR]
set -euo pipefail
build="${1:-build}"
cd "$(dirname "$0")/.."
echo "# $(date -u +%F) on $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2)"
for b in phase unwrap geometry sim pipeline mesh ios; do
  if [ -x "$build/bench/${b}_benchmark" ]; then
    echo "## ${b}_benchmark"
    "$build/bench/${b}_benchmark" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
  fi
done
echo "## mesh kernels against Open3D"
/usr/bin/python3 bench/mesh_peers.py --build "$build"
if [ -x "$build/src/fringe/merge/merge_benchmark" ]; then
  echo "## merge_benchmark"
  "$build/src/fringe/merge/merge_benchmark" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
fi
echo "## TSDF fusion against Open3D"
/usr/bin/python3 bench/merge_peers.py --tool "$build/src/fringe/merge/merge_tool" --repeat 5 --threads 2
echo "## registration against Open3D (a 12-view turntable scan of the molar)"
/usr/bin/python3 bench/register_peers.py --build "$build" --scene tooth-360 --views 12 --pairs 6 \
  --seeds 20 --starts 100
if [ -x "$build/src/fringe/ios/ios_evaluate_benchmark" ]; then
  echo "## ios_evaluate_benchmark"
  "$build/src/fringe/ios/ios_evaluate_benchmark" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true
fi
echo "## intraoral scanner: full-arch trueness, precision, error budget (about an hour)"
/usr/bin/python3 bench/ios_accuracy.py --fringe "$build/apps/cli/fringe" --out /tmp/ios_accuracy --seeds 5 \
  --scan-flags "--camera-width 320 --speed 20 --rate 8"
echo "## end to end against numpy"
/usr/bin/python3 bench/compare_peers.py "$build"
