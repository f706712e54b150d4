#include "gui_settings.h"

#include <QDir>

namespace lasersnap::gui {

namespace {
constexpr int kMaxRecent = 8;
}

GuiSettings::GuiSettings() : settings_(QStringLiteral("LaserSnap"), QStringLiteral("lasersnap-studio")) {}

QString GuiSettings::last_folder(const QString& purpose) const {
  return settings_.value(QStringLiteral("folders/") + purpose, QDir::homePath()).toString();
}

void GuiSettings::set_last_folder(const QString& purpose, const QString& folder) {
  settings_.setValue(QStringLiteral("folders/") + purpose, folder);
}

QList<RecentPair> GuiSettings::recent_pairs() const {
  QList<RecentPair> pairs;
  const QStringList lasers = settings_.value(QStringLiteral("recent/laser")).toStringList();
  const QStringList textures = settings_.value(QStringLiteral("recent/texture")).toStringList();
  for (int i = 0; i < lasers.size() && i < textures.size(); ++i) {
    pairs.push_back({lasers[i], textures[i]});
  }
  return pairs;
}

void GuiSettings::add_recent_pair(const RecentPair& pair) {
  QList<RecentPair> pairs = recent_pairs();
  for (int i = pairs.size() - 1; i >= 0; --i) {
    if (pairs[i].laser_path == pair.laser_path && pairs[i].texture_path == pair.texture_path) {
      pairs.removeAt(i);
    }
  }
  pairs.prepend(pair);
  while (pairs.size() > kMaxRecent) pairs.removeLast();
  QStringList lasers, textures;
  for (const RecentPair& p : pairs) {
    lasers << p.laser_path;
    textures << p.texture_path;
  }
  settings_.setValue(QStringLiteral("recent/laser"), lasers);
  settings_.setValue(QStringLiteral("recent/texture"), textures);
}

void GuiSettings::clear_recent_pairs() {
  settings_.remove(QStringLiteral("recent"));
}

QString GuiSettings::rig_path() const { return settings_.value(QStringLiteral("rig/path")).toString(); }
void GuiSettings::set_rig_path(const QString& path) { settings_.setValue(QStringLiteral("rig/path"), path); }

int GuiSettings::render_mode() const { return settings_.value(QStringLiteral("view/render_mode"), 0).toInt(); }
void GuiSettings::set_render_mode(int mode) { settings_.setValue(QStringLiteral("view/render_mode"), mode); }
bool GuiSettings::silhouette() const { return settings_.value(QStringLiteral("view/silhouette"), false).toBool(); }
void GuiSettings::set_silhouette(bool on) { settings_.setValue(QStringLiteral("view/silhouette"), on); }

bool GuiSettings::overlay_visible(int overlay) const {
  return settings_.value(QStringLiteral("view/overlay_%1").arg(overlay), true).toBool();
}
void GuiSettings::set_overlay_visible(int overlay, bool on) {
  settings_.setValue(QStringLiteral("view/overlay_%1").arg(overlay), on);
}

void GuiSettings::LoadOptions(ReconstructionOptions& options) const {
  const ReconstructionOptions defaults;
  options.extraction.laser_channel =
      settings_.value(QStringLiteral("params/laser_channel"), defaults.extraction.laser_channel).toInt();
  if (settings_.value(QStringLiteral("params/auto_threshold"), true).toBool()) {
    options.extraction.threshold.reset();
  } else {
    options.extraction.threshold = settings_.value(QStringLiteral("params/threshold"), 5.0).toDouble();
  }
  options.holes.enabled = settings_.value(QStringLiteral("params/fill_holes"), defaults.holes.enabled).toBool();
  options.tracking.enabled =
      settings_.value(QStringLiteral("params/track_lines"), defaults.tracking.enabled).toBool();
  options.alignment.enabled =
      settings_.value(QStringLiteral("params/align_texture"), defaults.alignment.enabled).toBool();
  options.triangulation.sample_step_px =
      settings_.value(QStringLiteral("params/sampling_step"), defaults.triangulation.sample_step_px).toInt();
  // A corrupt settings file must not make the studio unusable.
  if (options.extraction.laser_channel < 0 || options.extraction.laser_channel > 2) {
    options.extraction.laser_channel = defaults.extraction.laser_channel;
  }
  if (options.triangulation.sample_step_px < 0 || options.triangulation.sample_step_px > 100) {
    options.triangulation.sample_step_px = defaults.triangulation.sample_step_px;
  }
}

void GuiSettings::SaveOptions(const ReconstructionOptions& options) {
  settings_.setValue(QStringLiteral("params/laser_channel"), options.extraction.laser_channel);
  settings_.setValue(QStringLiteral("params/auto_threshold"), !options.extraction.threshold.has_value());
  if (options.extraction.threshold) {
    settings_.setValue(QStringLiteral("params/threshold"), *options.extraction.threshold);
  }
  settings_.setValue(QStringLiteral("params/fill_holes"), options.holes.enabled);
  settings_.setValue(QStringLiteral("params/track_lines"), options.tracking.enabled);
  settings_.setValue(QStringLiteral("params/align_texture"), options.alignment.enabled);
  settings_.setValue(QStringLiteral("params/sampling_step"), options.triangulation.sample_step_px);
}

QByteArray GuiSettings::window_geometry() const {
  return settings_.value(QStringLiteral("window/geometry")).toByteArray();
}
QByteArray GuiSettings::window_state() const {
  return settings_.value(QStringLiteral("window/state")).toByteArray();
}
void GuiSettings::set_window_layout(const QByteArray& geometry, const QByteArray& state) {
  settings_.setValue(QStringLiteral("window/geometry"), geometry);
  settings_.setValue(QStringLiteral("window/state"), state);
}

}  // namespace lasersnap::gui
