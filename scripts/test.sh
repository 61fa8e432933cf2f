#!/usr/bin/env bash
# Builds amrg (build/) and runs the whole test suite.
# AMRG_SANITIZE=1 builds into build-asan/ with AddressSanitizer + UBSan instead.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${AMRG_SANITIZE:-0}" = 1 ]; then
  export AMRG_BUILD_DIR=build-asan
  # -O1 -g1 (line tables: what the sanitizers' reports print): at -O2 -g the
  # sanitized build took ~40 min on 2 cores, most of it optimising
  # instrumented templates; -O1 is what AddressSanitizer's own docs advise.
  ./scripts/build.sh -DAMRG_SANITIZE=ON -DAMRG_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG"
else
  export AMRG_BUILD_DIR=build
  ./scripts/build.sh
fi
ctest --test-dir "$AMRG_BUILD_DIR" --output-on-failure -j"$(nproc)"
