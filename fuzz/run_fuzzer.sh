#!/usr/bin/env bash
# Runs one fuzzer for a bounded time: first every seed (a committed regression input that
# fails, fails the test), then mutations. New inputs it finds go to WORK/corpus (kept between
# runs), a failing input to WORK/ with the report. The mutations follow COW_FUZZ_SEED (1 unless
# set), so a test run from a clean tree explores the same inputs each time.
# Usage: run_fuzzer.sh FUZZER SEED_DIR WORK_DIR SECONDS
set -euo pipefail
fuzzer=$1 seeds=$2 work=$3 seconds=$4
mkdir -p "$work/corpus"
symbolizer=$(command -v llvm-symbolizer-14 || command -v llvm-symbolizer || true)
export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1${symbolizer:+:external_symbolizer_path=$symbolizer}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
exec "$fuzzer" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
  -seed="${COW_FUZZ_SEED:-1}" -print_final_stats=1 -artifact_prefix="$work/" "$work/corpus" "$seeds"
