// The benchmarks' main: Google Benchmark's, after the process setting the applications use.
#include <benchmark/benchmark.h>

#include "lasersnap/core/memory.h"

// As the applications run: freed memory is kept for the next iteration (memory.h).
int main(int argc, char** argv) {
  lasersnap::RetainFreedMemory();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
