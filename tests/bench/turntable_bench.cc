// Turntable benchmark (issue 7): 400 frames of 960x720 (JPEG, as a webcam delivers them) of the
// virtual turntable -> decode -> line centres -> object frame -> merge + normals -> watertight
// mesh. Goal: under 15 s on two cores. Counters give each step's share and milliseconds, and
// cpu_s the CPU time (user + system, all threads) of one run.
#include <benchmark/benchmark.h>

#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <map>

#include <opencv2/imgcodecs.hpp>

#include "lasersnap/sim/turntable_render.h"
#include "lasersnap/turntable/scan.h"

namespace {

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

double ProcessCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// One run = the whole pipeline from JPEG bytes: ScanFromSource decodes each frame on the worker
// thread that processes it (2 threads here), then merge, surface. The wall time of "process
// frames" is split between decoding and line finding + triangulation by their thread times.
void BM_Turntable400Frames(benchmark::State& state) {
  const Frames& f = GetFrames();
  ScanOptions options;
  options.surface.method = state.range(0) == 0 ? lasersnap::turntable::SurfaceMethod::kPoisson
                                               : lasersnap::turntable::SurfaceMethod::kAlphaWrap;
  std::map<std::string, double> total_ms;
  double cpu_s = 0;
  size_t faces = 0;
  for (auto _ : state) {
    const double cpu0 = ProcessCpuSeconds();
    const auto result = lasersnap::turntable::ScanFromSource(
        f.jpeg.size(),
        [&](size_t k) { return std::make_pair(cv::imdecode(f.jpeg[k], cv::IMREAD_COLOR), cv::Mat()); },
        f.tt.rig, options);
    cpu_s += ProcessCpuSeconds() - cpu0;
    const double thread_ms = result.read_thread_ms + result.lines_thread_ms;
    for (const auto& [stage, ms] : result.stage_ms) {
      if (stage == "process frames" && thread_ms > 0) {
        total_ms["decode"] += ms * result.read_thread_ms / thread_ms;
        total_ms["lines + triangulation"] += ms * result.lines_thread_ms / thread_ms;
      } else {
        total_ms[stage] += ms;
      }
    }
    faces = result.mesh.NumFaces();
    benchmark::DoNotOptimize(faces);
  }
  double sum = 0;
  for (const auto& [stage, ms] : total_ms) sum += ms;
  for (const auto& [stage, ms] : total_ms) {
    state.counters["share_" + stage] = ms / sum;
    state.counters["ms_" + stage] = ms / state.iterations();
  }
  state.counters["cpu_s"] = cpu_s / state.iterations();
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_Turntable400Frames)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(3)
    ->ReportAggregatesOnly(false)->UseRealTime();

}  // namespace
