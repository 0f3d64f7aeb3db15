#!/usr/bin/env bash
# Sets up (idempotent), builds once, and runs the whole test suite in parallel: the GoogleTest
# and command-line tests (g++ build), then the fuzzers of the input readers (clang build with
# AddressSanitizer and UndefinedBehaviorSanitizer, COW_FUZZ_SECONDS each). Arguments go to
# both ctest runs (e.g. -R House).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
BUILD="${COW_BUILD_DIR:-build}"
FUZZ_BUILD="${COW_FUZZ_BUILD_DIR:-$BUILD-fuzz}"
cmake -G Ninja -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DCOW_BUILD_TESTS=ON -DCOW_BUILD_BENCH=ON >/dev/null
cmake --build "$BUILD"
cmake -G Ninja -S . -B "$FUZZ_BUILD" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++-14 \
  -DCOW_BUILD_FUZZERS=ON -DCOW_FUZZ_SECONDS="${COW_FUZZ_SECONDS:-20}" >/dev/null
cmake --build "$FUZZ_BUILD"
ctest --test-dir "$BUILD" --output-on-failure -j "$(nproc)" "$@"
ctest --test-dir "$FUZZ_BUILD" --output-on-failure -j "$(nproc)" "$@"
