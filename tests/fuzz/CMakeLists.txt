# Fuzzing the rig parser (issue 2).
#
# Always: a replay driver built with the project compiler that runs the committed seed corpus and
# a few thousand deterministic mutations (ctest fuzz/rig_parser_replay).
# With Clang: a real libFuzzer target, fuzz_rig_parser, built with -fsanitize=fuzzer,address;
# the parser sources are compiled a second time with coverage instrumentation so libFuzzer is
# guided by the parser itself, not only by the entry point. Run it e.g. with
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DLASERSNAP_BUILD_GUI=OFF
#   cmake --build build-fuzz --target fuzz_rig_parser
#   build-fuzz/tests/fuzz/fuzz_rig_parser -dict=tests/fuzz/rig.dict -max_total_time=300 \
#       NEW_CORPUS_DIR tests/fuzz/corpus/rig

add_executable(fuzz_rig_parser_replay rig_parser_fuzz.cc rig_parser_replay.cc)
target_link_libraries(fuzz_rig_parser_replay PRIVATE lasersnap_io)
target_compile_options(fuzz_rig_parser_replay PRIVATE ${LASERSNAP_WARNINGS})
if(LASERSNAP_BUILD_TESTS)
  add_test(NAME fuzz/rig_parser_replay
           COMMAND fuzz_rig_parser_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/rig 6000)
  set_tests_properties(fuzz/rig_parser_replay PROPERTIES TIMEOUT 120
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endif()

if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set(fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
      -fno-omit-frame-pointer -g)
  add_library(lasersnap_rig_parser_fuzzed STATIC
      ${PROJECT_SOURCE_DIR}/src/io/rig_file.cc
      ${PROJECT_SOURCE_DIR}/src/io/atomic_file.cc
      ${PROJECT_SOURCE_DIR}/src/core/rig.cc)
  target_include_directories(lasersnap_rig_parser_fuzzed PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(lasersnap_rig_parser_fuzzed PUBLIC opencv_core opencv_imgproc)
  target_compile_options(lasersnap_rig_parser_fuzzed PRIVATE ${LASERSNAP_WARNINGS} ${fuzz_flags})
  add_executable(fuzz_rig_parser rig_parser_fuzz.cc)
  target_link_libraries(fuzz_rig_parser PRIVATE lasersnap_rig_parser_fuzzed)
  target_compile_options(fuzz_rig_parser PRIVATE ${LASERSNAP_WARNINGS}
      -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
  target_link_options(fuzz_rig_parser PRIVATE -fsanitize=fuzzer,address,undefined)
endif()
