#!/usr/bin/env bash
# Fresh Debian 12 -> textured mesh: installs what is missing, builds (Release, with the desktop
# app), and reconstructs the bundled sample pair into out/head.obj (+ .mtl + texture).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup-debian.sh
# ccache keys on relative paths, so a fresh clone reuses earlier compilations.
export CCACHE_BASEDIR="$PWD"
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release -DLASERSNAP_BUILD_TESTS=OFF \
      -DLASERSNAP_BUILD_BENCHMARKS=OFF
cmake --build build/release -j "$(nproc)"
mkdir -p out
./build/release/lasersnap reconstruct --laser sample_images/head/laser.jpg \
    --texture sample_images/head/texture.jpg --rig sample_images/head/rig.yml \
    --output out/head.obj --json-report out/head.json
echo "demo: open out/head.obj in any mesh viewer, or run ./build/release/lasersnap-studio"
