#!/usr/bin/env bash
# Sets up (idempotent), builds once, and runs the whole test suite in parallel.
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
BUILD="${COW_BUILD_DIR:-build}"
cmake -G Ninja -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release -DCOW_BUILD_TESTS=ON -DCOW_BUILD_BENCH=ON >/dev/null
cmake --build "$BUILD"
ctest --test-dir "$BUILD" --output-on-failure -j "$(nproc)" "$@"
