#include "cli_progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace lasersnap::cli {

CliProgress::CliProgress() : tty_(isatty(STDERR_FILENO) == 1) {}
CliProgress::~CliProgress() { Finish(); }

void CliProgress::Update(double fraction, std::string_view stage) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int percent = static_cast<int>(std::clamp(fraction, 0.0, 1.0) * 100.0 + 0.5);
  if (tty_) {
    const int width = 30, filled = percent * width / 100;
    std::fprintf(stderr, "\r[%s%s] %3d%% %-32.*s", std::string(filled, '#').c_str(),
                 std::string(width - filled, ' ').c_str(), percent, static_cast<int>(stage.size()),
                 stage.data());
    std::fflush(stderr);
  } else if (stage != last_stage_ || percent >= last_percent_ + 10) {
    std::fprintf(stderr, "lasersnap: %3d%% %.*s\n", percent, static_cast<int>(stage.size()),
                 stage.data());
  } else {
    return;
  }
  last_stage_ = stage;
  last_percent_ = percent;
}

void CliProgress::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (tty_ && last_percent_ >= 0 && !finished_) std::fputs("\n", stderr);
  finished_ = true;
}

}  // namespace lasersnap::cli
