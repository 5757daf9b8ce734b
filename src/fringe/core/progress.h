// Progress reporting for long work (simulation, reconstruction, evaluation).
//
// Library code reports through a Progress object that the caller owns; the CLI draws a bar,
// a GUI a widget, tests nothing. Reporting is cheap and thread-safe.
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <string_view>

namespace fringe {

/// Receives (stage name, fraction done in [0, 1]). Called from the thread that does the work.
using ProgressCallback = std::function<void(std::string_view stage, double fraction)>;

/// A stage of work with a known number of steps; reports to an optional callback.
class Progress {
 public:
  /// `callback` may be empty (no reporting).
  Progress(ProgressCallback callback, std::string stage, long total_steps);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  /// Marks `steps` more steps done; thread-safe; reports at most every 1 % of the total.
  void Advance(long steps = 1);

 private:
  ProgressCallback callback_;
  std::string stage_;
  long total_steps_;
  std::atomic<long> done_{0};
  std::atomic<long> last_reported_{-1};
};

/// A callback that draws a one-line text bar on stderr when stderr is a terminal, and
/// prints one line per finished stage otherwise.
ProgressCallback MakeTerminalProgressBar();

}  // namespace fringe
