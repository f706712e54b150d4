#include "parameters_panel.h"

#include <QCheckBox>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QPushButton>
#include <QSpinBox>
#include <QVBoxLayout>

#include "svg_icon.h"

namespace lasersnap::gui {

ParametersPanel::ParametersPanel(QWidget* parent) : QWidget(parent) {
  auto* layout = new QVBoxLayout(this);

  auto* extraction = new QGroupBox(tr("Line extraction"), this);
  auto* ef = new QFormLayout(extraction);
  channel_ = new QComboBox(extraction);
  channel_->setObjectName(QStringLiteral("laserChannel"));
  channel_->addItem(tr("Red"), 2);
  channel_->addItem(tr("Green"), 1);
  channel_->addItem(tr("Blue"), 0);
  channel_->setToolTip(tr("Colour channel the laser shows in (the paper's lasers are red)"));
  ef->addRow(tr("Laser channel"), channel_);

  auto_threshold_ = new QCheckBox(tr("Automatic"), extraction);
  auto_threshold_->setObjectName(QStringLiteral("autoThreshold"));
  auto_threshold_->setChecked(true);
  threshold_used_ = new QLabel(extraction);
  threshold_used_->setObjectName(QStringLiteral("thresholdUsed"));
  auto* auto_row = new QHBoxLayout;
  auto_row->addWidget(auto_threshold_);
  auto_row->addWidget(threshold_used_, 1);
  ef->addRow(tr("Peak threshold"), auto_row);
  threshold_ = new QDoubleSpinBox(extraction);
  threshold_->setObjectName(QStringLiteral("threshold"));
  threshold_->setRange(1.0, 254.0);
  threshold_->setDecimals(1);
  threshold_->setValue(5.0);
  threshold_->setSuffix(tr(" / 255"));
  threshold_->setEnabled(false);
  threshold_->setToolTip(tr("Laser-channel level a peak must exceed (paper: 5/255)"));
  ef->addRow(QString(), threshold_);
  layout->addWidget(extraction);

  auto* surface = new QGroupBox(tr("Surface"), this);
  auto* sf = new QFormLayout(surface);
  fill_holes_ = new QCheckBox(tr("Fill holes along lines"), surface);
  fill_holes_->setObjectName(QStringLiteral("fillHoles"));
  fill_holes_->setChecked(true);
  fill_holes_->setToolTip(tr("Bridge gaps of each line in 3D (section 4.3.1), and span lines lost for a "
                             "stretch with faces where the surface allows; off keeps every hole open"));
  sf->addRow(fill_holes_);
  track_lines_ = new QCheckBox(tr("Follow lines where they fade"), surface);
  track_lines_->setObjectName(QStringLiteral("trackLines"));
  track_lines_->setChecked(true);
  track_lines_->setToolTip(tr("Trace each labelled line past its ends in the unsmoothed photo, where it "
                              "fades and crowds at a limb or a grazing flank (ids unchanged)"));
  sf->addRow(track_lines_);
  align_texture_ = new QCheckBox(tr("Align the texture photo"), surface);
  align_texture_->setObjectName(QStringLiteral("alignTexture"));
  align_texture_->setChecked(true);
  align_texture_->setToolTip(tr("Move the texture photo onto the laser photo when the camera shifted "
                                "between the two shots (measured on the scene's edges; left as it is "
                                "when the shift is too small or too uncertain)"));
  sf->addRow(align_texture_);
  sampling_step_ = new QSpinBox(surface);
  sampling_step_->setObjectName(QStringLiteral("samplingStep"));
  sampling_step_->setRange(0, 100);
  sampling_step_->setSpecialValueText(tr("auto"));  // 0: 2 px per 640 px of photo width
  sampling_step_->setValue(0);
  sampling_step_->setSuffix(tr(" px"));
  sampling_step_->setToolTip(tr("Keep every n-th column of each line (the paper uses 50); auto "
                                "samples every 2 px per 640 px of photo width"));
  sf->addRow(tr("Sampling step"), sampling_step_);
  layout->addWidget(surface);

  auto_update_ = new QCheckBox(tr("Update when a value changes"), this);
  auto_update_->setObjectName(QStringLiteral("autoUpdate"));
  auto_update_->setChecked(true);
  layout->addWidget(auto_update_);
  reconstruct_ = new QPushButton(SvgIcon(QStringLiteral(":/icons/reconstruct.svg")),
                                 tr("Reconstruct"), this);
  reconstruct_->setObjectName(QStringLiteral("reconstructButton"));
  layout->addWidget(reconstruct_);

  auto* result = new QGroupBox(tr("Last reconstruction"), this);
  auto* rl = new QVBoxLayout(result);
  summary_ = new QLabel(tr("Nothing reconstructed yet."), result);
  summary_->setObjectName(QStringLiteral("resultSummary"));
  summary_->setWordWrap(true);
  summary_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  rl->addWidget(summary_);
  layout->addWidget(result);
  layout->addStretch(1);

  auto changed = [this](JobKind kind) {
    if (!updating_) emit parametersChanged(kind);
  };
  connect(channel_, qOverload<int>(&QComboBox::currentIndexChanged), this,
          [changed](int) { changed(JobKind::kFull); });
  connect(auto_threshold_, &QCheckBox::toggled, this, [this, changed](bool on) {
    threshold_->setEnabled(!on);
    changed(JobKind::kFull);
  });
  connect(threshold_, qOverload<double>(&QDoubleSpinBox::valueChanged), this,
          [changed](double) { changed(JobKind::kFull); });
  connect(fill_holes_, &QCheckBox::toggled, this,
          [changed](bool) { changed(JobKind::kFromLabels); });
  // Tracking extends the labelled segments themselves: the run starts over.
  connect(track_lines_, &QCheckBox::toggled, this, [changed](bool) { changed(JobKind::kFull); });
  // The texture photo feeds the line extraction's albedo test: the run starts over.
  connect(align_texture_, &QCheckBox::toggled, this, [changed](bool) { changed(JobKind::kFull); });
  connect(sampling_step_, qOverload<int>(&QSpinBox::valueChanged), this,
          [changed](int) { changed(JobKind::kFromLabels); });
  connect(reconstruct_, &QPushButton::clicked, this, &ParametersPanel::reconstructRequested);
}

void ParametersPanel::ApplyTo(ReconstructionOptions& options) const {
  options.extraction.laser_channel = channel_->currentData().toInt();
  if (auto_threshold_->isChecked()) {
    options.extraction.threshold.reset();
  } else {
    options.extraction.threshold = threshold_->value();
  }
  options.holes.enabled = fill_holes_->isChecked();
  options.tracking.enabled = track_lines_->isChecked();
  options.alignment.enabled = align_texture_->isChecked();
  options.triangulation.sample_step_px = sampling_step_->value();
}

void ParametersPanel::SetFrom(const ReconstructionOptions& options) {
  updating_ = true;
  const int index = channel_->findData(options.extraction.laser_channel);
  channel_->setCurrentIndex(index >= 0 ? index : 0);
  auto_threshold_->setChecked(!options.extraction.threshold.has_value());
  if (options.extraction.threshold) threshold_->setValue(*options.extraction.threshold);
  threshold_->setEnabled(!auto_threshold_->isChecked());
  fill_holes_->setChecked(options.holes.enabled);
  track_lines_->setChecked(options.tracking.enabled);
  align_texture_->setChecked(options.alignment.enabled);
  sampling_step_->setValue(options.triangulation.sample_step_px);
  updating_ = false;
}

bool ParametersPanel::auto_update() const { return auto_update_->isChecked(); }
void ParametersPanel::SetAutoUpdate(bool on) { auto_update_->setChecked(on); }
void ParametersPanel::SetResultSummary(const QString& html) { summary_->setText(html); }

void ParametersPanel::SetThresholdUsed(double threshold) {
  threshold_used_->setText(threshold > 0 ? tr("(used %1)").arg(threshold, 0, 'f', 1) : QString());
}

void ParametersPanel::SetBusy(bool busy) { reconstruct_->setEnabled(!busy); }

}  // namespace lasersnap::gui
