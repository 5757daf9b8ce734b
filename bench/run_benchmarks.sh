#!/usr/bin/env bash
# Runs every kernel benchmark and the end-to-end peer comparison; prints Markdown-ready
# output. Usage: bench/run_benchmarks.sh [BUILD_DIR]
set -euo pipefail
build="${1:-build}"
cd "$(dirname "$0")/.."
echo "# $(date -u +%F) on $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2)"
for b in phase unwrap geometry sim pipeline mesh; do
  if [ -x "$build/bench/${b}_benchmark" ]; then
    echo "## ${b}_benchmark"
    "$build/bench/${b}_benchmark" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
  fi
done
echo "## mesh kernels against Open3D"
/usr/bin/python3 bench/mesh_peers.py --build "$build"
echo "## end to end against numpy"
/usr/bin/python3 bench/compare_peers.py "$build"
