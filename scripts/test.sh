#!/usr/bin/env bash
# Installs what is missing, builds everything (Release, warnings as errors) and runs every test;
# then builds the non-GUI layers with AddressSanitizer + UndefinedBehaviorSanitizer and runs
# their tests again. The GUI tests are left out of the sanitizer run: Qt, VTK and Mesa's
# llvmpipe report their own leaks and uninstrumented-library noise, which would drown ours.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup-debian.sh
# ccache keys on relative paths, so a fresh clone reuses earlier compilations.
export CCACHE_BASEDIR="$PWD"
jobs="$(nproc)"
export CTEST_OUTPUT_ON_FAILURE=1

cmake -S . -B build/test -G Ninja -DCMAKE_BUILD_TYPE=Release -DLASERSNAP_WERROR=ON
cmake --build build/test -j "$jobs"
(cd build/test && ctest -j "$jobs" --timeout 900)

cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DLASERSNAP_SANITIZE=ON \
      -DLASERSNAP_BUILD_GUI=OFF -DLASERSNAP_BUILD_BENCHMARKS=OFF -DLASERSNAP_WERROR=ON
cmake --build build/asan -j "$jobs"
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
(cd build/asan && ctest -j "$jobs" --timeout 1800 -LE no_sanitizer)
