// The parameters dock: threshold (auto or value), laser channel, fill holes, sampling step.
// Each control knows which stages it affects (issue 5): threshold and channel change line
// extraction, so everything re-runs; fill holes and sampling step only change the stages after
// labelling, so ReconstructFromLabels suffices.
#pragma once

#include <QWidget>

#include "lasersnap/core/reconstruction.h"
#include "reconstruction_job.h"

class QCheckBox;
class QComboBox;
class QDoubleSpinBox;
class QLabel;
class QPushButton;
class QSpinBox;

namespace lasersnap::gui {

class ParametersPanel : public QWidget {
  Q_OBJECT

 public:
  explicit ParametersPanel(QWidget* parent = nullptr);

  // Applies the panel's values to `options` (other fields untouched).
  void ApplyTo(ReconstructionOptions& options) const;
  void SetFrom(const ReconstructionOptions& options);  // no signals

  bool auto_update() const;
  void SetAutoUpdate(bool on);
  void SetResultSummary(const QString& html);  // the "last reconstruction" box
  void SetThresholdUsed(double threshold);     // shown beside "automatic"
  void SetBusy(bool busy);                     // disables Reconstruct while a job runs

  // Controls by name, for the tests (they drive the real widgets).
  QCheckBox* auto_threshold_box() const { return auto_threshold_; }
  QDoubleSpinBox* threshold_box() const { return threshold_; }
  QComboBox* channel_box() const { return channel_; }
  QCheckBox* fill_holes_box() const { return fill_holes_; }
  QCheckBox* track_lines_box() const { return track_lines_; }
  QCheckBox* align_texture_box() const { return align_texture_; }
  QSpinBox* sampling_step_box() const { return sampling_step_; }
  QPushButton* reconstruct_button() const { return reconstruct_; }
  QLabel* summary_label() const { return summary_; }

 signals:
  // A value changed; `kind` says which stages must re-run.
  void parametersChanged(lasersnap::gui::JobKind kind);
  void reconstructRequested();

 private:
  QComboBox* channel_ = nullptr;
  QCheckBox* auto_threshold_ = nullptr;
  QDoubleSpinBox* threshold_ = nullptr;
  QLabel* threshold_used_ = nullptr;
  QCheckBox* fill_holes_ = nullptr;
  QCheckBox* track_lines_ = nullptr;
  QCheckBox* align_texture_ = nullptr;
  QSpinBox* sampling_step_ = nullptr;
  QCheckBox* auto_update_ = nullptr;
  QPushButton* reconstruct_ = nullptr;
  QLabel* summary_ = nullptr;
  bool updating_ = false;
};

}  // namespace lasersnap::gui
