// Wall-clock timing of stages, for the times the summaries and reports give.
#pragma once

#include <chrono>

namespace fringe {

/// Milliseconds from `start` to now, on the steady clock.
inline double MillisecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace fringe
