// Parallel loops over image rows on oneTBB. Bodies get a half-open row range and must not
// allocate per pixel; they may keep per-range scratch.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

namespace fringe {

/// Calls `body(row_begin, row_end)` over [0, rows) in parallel, in chunks of at least
/// `min_rows` rows.
template <typename Body>
void ParallelForRows(int rows, Body&& body, int min_rows = 8) {
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, min_rows),
                    [&](const tbb::blocked_range<int>& r) { body(r.begin(), r.end()); });
}

}  // namespace fringe
