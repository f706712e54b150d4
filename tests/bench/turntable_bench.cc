// Turntable benchmark (issue 7): 400 frames of 960x720 (JPEG, as a webcam delivers them) of the
// virtual turntable -> decode -> line centres -> object frame -> merge + normals -> watertight
// mesh. Goal: under 15 s on two cores. Counters give each step's share of the median run.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/scan.h"

namespace {

using lasersnap::turntable::ScanFromImages;
using lasersnap::turntable::ScanOptions;

struct Frames {
  lasersnap::sim::VirtualTurntable tt;
  std::vector<std::vector<uchar>> jpeg;
};

const Frames& GetFrames() {
  static const Frames frames = [] {
    lasersnap::sim::VirtualTurntableOptions o;
    o.image_size = cv::Size(960, 720);
    o.num_frames = 400;
    Frames f{lasersnap::sim::MakeVirtualTurntable(o), {}};
    lasersnap::sim::TurntableImaging imaging = lasersnap::sim::RealisticTurntableImaging();
    imaging.jpeg_quality = 0;  // encoded once below
    f.jpeg.resize(o.num_frames);
    cv::parallel_for_(cv::Range(0, o.num_frames), [&](const cv::Range& r) {
      for (int k = r.start; k < r.end; ++k) {
        const cv::Mat img = lasersnap::sim::RenderTurntableFrame(f.tt, k, 0, imaging);
        cv::imencode(".jpg", img, f.jpeg[k], {cv::IMWRITE_JPEG_QUALITY, 90});
      }
    });
    return f;
  }();
  return frames;
}

void BM_Turntable400Frames(benchmark::State& state) {
  const Frames& f = GetFrames();
  ScanOptions options;
  options.surface.method = state.range(0) == 0 ? lasersnap::turntable::SurfaceMethod::kPoisson
                                               : lasersnap::turntable::SurfaceMethod::kAlphaWrap;
  std::map<std::string, double> total_ms;
  size_t faces = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<cv::Mat> frames(f.jpeg.size());
    cv::parallel_for_(cv::Range(0, static_cast<int>(f.jpeg.size())), [&](const cv::Range& r) {
      for (int k = r.start; k < r.end; ++k) frames[k] = cv::imdecode(f.jpeg[k], cv::IMREAD_COLOR);
    });
    total_ms["decode"] += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const auto result = ScanFromImages(frames, {}, f.tt.rig, options);
    for (const auto& [stage, ms] : result.stage_ms) total_ms[stage] += ms;
    faces = result.mesh.NumFaces();
    benchmark::DoNotOptimize(faces);
  }
  double sum = 0;
  for (const auto& [stage, ms] : total_ms) sum += ms;
  for (const auto& [stage, ms] : total_ms) {
    state.counters["share_" + stage] = ms / sum;
    state.counters["ms_" + stage] = ms / state.iterations();
  }
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_Turntable400Frames)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(3)
    ->ReportAggregatesOnly(false)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
