#!/usr/bin/env bash
# Builds amrg (build/) and runs the whole test suite.
# AMRG_SANITIZE=1 builds into build-asan/ with AddressSanitizer + UBSan instead.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${AMRG_SANITIZE:-0}" = 1 ]; then
  export AMRG_BUILD_DIR=build-asan
  ./scripts/build.sh -DAMRG_SANITIZE=ON -DAMRG_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
else
  export AMRG_BUILD_DIR=build
  ./scripts/build.sh
fi
ctest --test-dir "$AMRG_BUILD_DIR" --output-on-failure -j"$(nproc)"
