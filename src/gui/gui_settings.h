// What the studio remembers between sessions (issue 5): last folders, recent pairs, the current
// rig file, view options, parameters, window layout. QSettings lives in the GUI layer only; the
// library never reads settings (STYLE.md: no global settings).
#pragma once

#include <QByteArray>
#include <QSettings>
#include <QString>
#include <QStringList>

#include "lasersnap/core/reconstruction.h"

namespace lasersnap::gui {

struct RecentPair {
  QString laser_path;
  QString texture_path;
};

class GuiSettings {
 public:
  GuiSettings();  // organisation "LaserSnap", application "lasersnap-studio"

  QString last_folder(const QString& purpose) const;  // "photos", "export", "rig", "calib"
  void set_last_folder(const QString& purpose, const QString& folder);

  QList<RecentPair> recent_pairs() const;  // newest first, at most 8
  void add_recent_pair(const RecentPair& pair);
  void clear_recent_pairs();

  QString rig_path() const;
  void set_rig_path(const QString& path);

  int render_mode() const;
  void set_render_mode(int mode);
  bool silhouette() const;
  void set_silhouette(bool on);
  bool overlay_visible(int overlay) const;
  void set_overlay_visible(int overlay, bool on);

  void LoadOptions(ReconstructionOptions& options) const;
  void SaveOptions(const ReconstructionOptions& options);

  QByteArray window_geometry() const;
  QByteArray window_state() const;
  void set_window_layout(const QByteArray& geometry, const QByteArray& state);

  void Sync() { settings_.sync(); }

 private:
  QSettings settings_;
};

}  // namespace lasersnap::gui
