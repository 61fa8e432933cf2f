#!/usr/bin/env bash
# Builds the libFuzzer targets with clang into build-fuzz/ and runs each one
# for SECONDS (default 180), one after the other.
#
#   fuzz/run.sh [SECONDS] [TARGET...]     TARGET: container obj_reader ply_reader roundtrip
#
# Each target starts from its seed corpus fuzz/corpus/TARGET/ and grows a
# working corpus in build-fuzz/corpus/TARGET/ (not committed); crashes,
# leaks, timeouts and out-of-memory inputs go to build-fuzz/artifacts/TARGET/.
# The log of each run is build-fuzz/TARGET.log; its last lines (execs, cov,
# ft) are printed. A crash found: add the input to fuzz/corpus/TARGET/ as a
# regression once it is fixed (replay_TARGET then runs it in ctest).
# Environment: JOBS (build parallelism, default 2), NO_BUILD=1 (run the
# binaries already in build-fuzz/), FUZZ_ARGS (more libFuzzer flags).
set -euo pipefail
cd "$(dirname "$0")/.."
SECONDS_PER_TARGET="${1:-180}"
shift || true
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then TARGETS=(container obj_reader ply_reader roundtrip); fi
BUILD=build-fuzz
if [ "${NO_BUILD:-0}" != 1 ]; then
  # -O1 -g1, as libFuzzer's docs build (and scripts/test.sh's sanitizer pass).
  cmake -S . -B "$BUILD" -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1 -DNDEBUG" \
    -DAMRG_BUILD_FUZZ=ON -DAMRG_BUILD_TESTS=OFF -DAMRG_BUILD_TOOLS=OFF -DAMRG_BUILD_BENCH=OFF >/dev/null
  cmake --build "$BUILD" -j"${JOBS:-2}" --target $(printf 'fuzz_%s ' "${TARGETS[@]}")
fi
for t in "${TARGETS[@]}"; do
  mkdir -p "$BUILD/corpus/$t" "$BUILD/artifacts/$t"
  dict=()
  if [ -f "fuzz/$t.dict" ]; then dict=(-dict="fuzz/$t.dict"); fi
  echo "== fuzz_$t for $SECONDS_PER_TARGET s"
  rc=0
  "$BUILD/fuzz_$t" "$BUILD/corpus/$t" "fuzz/corpus/$t" "${dict[@]}" \
    -max_total_time="$SECONDS_PER_TARGET" -timeout=20 -rss_limit_mb=3072 -max_len=65536 \
    -print_final_stats=1 -artifact_prefix="$BUILD/artifacts/$t/" ${FUZZ_ARGS:-} \
    > "$BUILD/$t.log" 2>&1 || rc=$?
  grep -E '^#[0-9]+\s.*(DONE|cov:)' "$BUILD/$t.log" | tail -1 || true
  grep -E '^stat::number_of_executed_units|^stat::peak_rss_mb' "$BUILD/$t.log" || true
  if [ "$rc" != 0 ]; then
    echo "fuzz_$t: exit $rc; see $BUILD/$t.log and $BUILD/artifacts/$t/"
    grep -E 'ERROR|SUMMARY|fuzz check failed|runtime error' "$BUILD/$t.log" | head -5 || true
  fi
done
