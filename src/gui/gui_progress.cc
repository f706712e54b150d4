#include "gui_progress.h"

namespace lasersnap::gui {

void GuiProgressSink::Update(double fraction, std::string_view stage) {
  if (on_update_) {
    on_update_(fraction, QString::fromUtf8(stage.data(), static_cast<int>(stage.size())));
  }
}

void GuiProgressSink::RequestCancel() {
  if (!cancel_requested_.load()) {
    cancel_ticks_.store(std::chrono::steady_clock::now().time_since_epoch().count());
    cancel_requested_.store(true);
  }
}

std::chrono::steady_clock::time_point GuiProgressSink::cancel_time() const {
  return std::chrono::steady_clock::time_point(
      std::chrono::steady_clock::duration(cancel_ticks_.load()));
}

}  // namespace lasersnap::gui
