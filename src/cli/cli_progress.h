// ProgressSink for the terminal: a bar when stderr is a terminal, plain lines otherwise.
#pragma once

#include <mutex>
#include <string>

#include "lasersnap/core/progress.h"

namespace lasersnap::cli {

class CliProgress : public ProgressSink {
 public:
  CliProgress();
  ~CliProgress() override;
  void Update(double fraction, std::string_view stage) override;
  void Finish();

 private:
  std::mutex mutex_;
  bool tty_ = false;
  bool finished_ = false;
  std::string last_stage_;
  int last_percent_ = -1;
};

}  // namespace lasersnap::cli
