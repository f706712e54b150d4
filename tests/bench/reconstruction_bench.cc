// Speed of every reconstruction stage and of the whole, at 640x480, 1280x960 and 1600x1200 (and
// the whole at a camera's 4000x3000), on virtual-rig photos of the head (realistic imaging),
// next to the time OpenCV takes to decode the same JPEG pair. Issue 3's goal: the whole (without decoding) under 3x the decode time.
// Run: build/tests/bench/reconstruction_bench --benchmark_repetitions=5
// BM_Whole and BM_WholeSerialLoops report cpu_ms, the CPU time per reconstruction.
#include <sys/resource.h>

#include <map>
#include <memory>

#include <benchmark/benchmark.h>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "lasersnap/core/reconstruction.h"
#include "lasersnap/sim/raster_render.h"
#include "lasersnap/sim/scene.h"

namespace lasersnap {
namespace {

struct Fixture {
  Rig rig;
  cv::Mat laser, texture;
  std::vector<uchar> laser_jpeg, texture_jpeg;
  ReconstructionResult result;  // of a full run, input to the single-stage benchmarks
  std::vector<Segment> labelled;  // the segments as labelling left them, before line tracking
};

const Fixture& Get(int width) {
  static std::map<int, std::unique_ptr<Fixture>> cache;
  auto& f = cache[width];
  if (!f) {
    f = std::make_unique<Fixture>();
    sim::ImagingOptions imaging = sim::RealisticImaging();
    // A camera-sized photo needs no supersampling to sample its 14 px lines (and would take
    // 13 s to render with it).
    imaging.supersample = width > 2048 ? 1 : 2;
    const sim::RasterShot shot = sim::RenderRasterShot(*sim::MakeScene("head"), MakePrototypeRig(width), imaging);
    f->rig = shot.rig;
    f->laser_jpeg = shot.laser_jpeg;
    f->texture_jpeg = shot.texture_jpeg;
    f->laser = shot.laser_bgr;
    f->texture = shot.texture_bgr;
    f->result = Reconstruct(f->laser, f->texture, f->rig, ReconstructionOptions{});
    ReconstructionOptions untracked;
    untracked.tracking.enabled = false;
    f->labelled = Reconstruct(f->laser, f->texture, f->rig, untracked).segments;
  }
  return *f;
}

void BM_DecodeJpegPair(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    benchmark::DoNotOptimize(cv::imdecode(f.laser_jpeg, cv::IMREAD_COLOR));
    benchmark::DoNotOptimize(cv::imdecode(f.texture_jpeg, cv::IMREAD_COLOR));
  }
}

double ProcessCpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// cpu_ms: the process's CPU time per reconstruction, all threads (OpenCV's parallel loops'
// idle workers spin, so it overstates the work; BM_WholeSerialLoops measures the work).
void BM_Whole(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) benchmark::DoNotOptimize(Reconstruct(f.laser, f.texture, f.rig, ReconstructionOptions{}));
  state.counters["cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu0) / static_cast<double>(state.iterations());
  state.counters["vertices"] = static_cast<double>(f.result.mesh.NumVertices());
}

// The whole without the texture photo's alignment (--no-align-texture): what it costs.
void BM_WholeUnaligned(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  ReconstructionOptions options;
  options.alignment.enabled = false;
  for (auto _ : state) benchmark::DoNotOptimize(Reconstruct(f.laser, f.texture, f.rig, options));
}

// The whole with OpenCV's parallel loops run on the calling thread (the CGAL triangulation
// still runs on its own thread): its cpu_ms is the work itself, and half of it the least the
// whole can take on two cores.
void BM_WholeSerialLoops(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  const int threads = cv::getNumThreads();
  cv::setNumThreads(0);
  const double cpu0 = ProcessCpuSeconds();
  for (auto _ : state) benchmark::DoNotOptimize(Reconstruct(f.laser, f.texture, f.rig, ReconstructionOptions{}));
  state.counters["cpu_ms"] = 1e3 * (ProcessCpuSeconds() - cpu0) / static_cast<double>(state.iterations());
  cv::setNumThreads(threads);
}

// The texture photo's shift (here none: the estimate and its checks, no warp).
void BM_EstimateTextureShift(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(EstimateTextureShift(f.laser, f.texture, 2, TextureAlignmentOptions{}));
}

// Moving the texture photo by a fraction of a pixel, as an applied alignment does.
void BM_AlignTexture(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  TextureAlignment shift;
  shift.shift_px = {2.4, -1.7};
  shift.measured = shift.applied = true;
  for (auto _ : state) benchmark::DoNotOptimize(AlignedTexture(f.texture, shift));
}

void BM_ExtractLines(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(ExtractLinePeaks(f.laser, LineExtractionOptions{}, f.texture));
}

void BM_Segments(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(GroupIntoSegments(f.result.peaks, SegmentOptions{}));
}

void BM_Label(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<Segment> segments = GroupIntoSegments(f.result.peaks, SegmentOptions{});
    state.ResumeTiming();
    benchmark::DoNotOptimize(LabelSegments(segments, f.rig, LabelOptions{}));
  }
}

void BM_TrackLines(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  const ReconstructionOptions o = ScaledToImage(ReconstructionOptions{}, f.rig.camera.image_width);
  for (auto _ : state) {
    state.PauseTiming();
    std::vector<Segment> segments = f.labelled;
    state.ResumeTiming();
    benchmark::DoNotOptimize(ExtendLabelledLines(segments, f.result.peaks, o.tracking, o.segments.smoothing_half_window));
  }
}

void BM_Triangulate(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(TriangulateSegments(f.result.segments, f.rig, TriangulationOptions{}));
}

void BM_RemoveOutliers(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(RemoveOutliers(f.result.samples, CleanupOptions{}));
}

void BM_FillHoles(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(FillHoles(f.result.cleanup.kept, f.rig, HoleFillOptions{}));
}

void BM_BuildMesh(benchmark::State& state) {
  const Fixture& f = Get(static_cast<int>(state.range(0)));
  std::vector<Sample3D> all = f.result.cleanup.kept;
  all.insert(all.end(), f.result.filled.begin(), f.result.filled.end());
  for (auto _ : state) benchmark::DoNotOptimize(BuildMesh(all, f.rig, f.texture, MeshOptions{}));
}

#define LASERSNAP_SIZES ->Arg(640)->Arg(1280)->Arg(1600)->Unit(benchmark::kMillisecond)->UseRealTime()
// A 12 MP camera's 4000x3000 pair, reconstructed at its 2000x1500 working size
// (ReconstructionOptions::max_working_width_px), against decoding the pair.
#define LASERSNAP_CAMERA_SIZE ->Arg(4000)->Unit(benchmark::kMillisecond)->UseRealTime()
BENCHMARK(BM_DecodeJpegPair) LASERSNAP_CAMERA_SIZE;
BENCHMARK(BM_Whole) LASERSNAP_CAMERA_SIZE;
BENCHMARK(BM_DecodeJpegPair) LASERSNAP_SIZES;
BENCHMARK(BM_Whole) LASERSNAP_SIZES;
BENCHMARK(BM_WholeUnaligned) LASERSNAP_SIZES;
BENCHMARK(BM_WholeSerialLoops) LASERSNAP_SIZES;
BENCHMARK(BM_EstimateTextureShift) LASERSNAP_SIZES;
BENCHMARK(BM_EstimateTextureShift) LASERSNAP_CAMERA_SIZE;
BENCHMARK(BM_AlignTexture) LASERSNAP_SIZES;
BENCHMARK(BM_ExtractLines) LASERSNAP_SIZES;
BENCHMARK(BM_Segments) LASERSNAP_SIZES;
BENCHMARK(BM_Label) LASERSNAP_SIZES;
BENCHMARK(BM_TrackLines) LASERSNAP_SIZES;
BENCHMARK(BM_Triangulate) LASERSNAP_SIZES;
BENCHMARK(BM_RemoveOutliers) LASERSNAP_SIZES;
BENCHMARK(BM_FillHoles) LASERSNAP_SIZES;
BENCHMARK(BM_BuildMesh) LASERSNAP_SIZES;

}  // namespace
}  // namespace lasersnap
