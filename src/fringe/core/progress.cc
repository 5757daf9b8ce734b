#include "fringe/core/progress.h"

#include <unistd.h>

#include <cstdio>
#include <memory>
#include <mutex>

namespace fringe {

Progress::Progress(ProgressCallback callback, std::string stage, long total_steps)
    : callback_(std::move(callback)), stage_(std::move(stage)), total_steps_(total_steps) {
  if (callback_) callback_(stage_, 0.0);
}

Progress::~Progress() {
  if (callback_) callback_(stage_, 1.0);
}

void Progress::Advance(long steps) {
  if (!callback_ || total_steps_ <= 0) return;
  const long done = done_.fetch_add(steps) + steps;
  const long percent = done * 100 / total_steps_;
  long last = last_reported_.load();
  if (percent > last && percent < 100 && last_reported_.compare_exchange_strong(last, percent)) {
    callback_(stage_, static_cast<double>(done) / static_cast<double>(total_steps_));
  }
}

ProgressCallback MakeTerminalProgressBar() {
  const bool tty = isatty(fileno(stderr)) != 0;
  auto mutex = std::make_shared<std::mutex>();
  return [tty, mutex](std::string_view stage, double fraction) {
    std::lock_guard<std::mutex> lock(*mutex);
    if (tty) {
      constexpr int kWidth = 30;
      const int filled = static_cast<int>(fraction * kWidth + 0.5);
      std::fprintf(stderr, "\r%-24.*s [", static_cast<int>(stage.size()), stage.data());
      for (int i = 0; i < kWidth; ++i) std::fputc(i < filled ? '#' : '.', stderr);
      std::fprintf(stderr, "] %3d%%", static_cast<int>(fraction * 100 + 0.5));
      if (fraction >= 1.0) std::fputc('\n', stderr);
      std::fflush(stderr);
    } else if (fraction >= 1.0) {
      std::fprintf(stderr, "%.*s: done\n", static_cast<int>(stage.size()), stage.data());
    }
  };
}

}  // namespace fringe
