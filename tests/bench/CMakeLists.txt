find_package(benchmark REQUIRED)
# Each *_bench.cc here is one Google Benchmark executable (not a CTest test: speed lives in
# benchmarks, never in timed tests). Run e.g. build/tests/bench/reconstruction_bench.
foreach(bench reconstruction_bench turntable_bench)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${bench}.cc)
    add_executable(${bench} ${bench}.cc bench_main.cc)
    target_link_libraries(${bench} PRIVATE lasersnap_core lasersnap_io lasersnap_sim
                          lasersnap_turntable benchmark::benchmark)
    target_compile_options(${bench} PRIVATE ${LASERSNAP_WARNINGS})
    target_compile_definitions(${bench} PRIVATE LASERSNAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endif()
endforeach()
