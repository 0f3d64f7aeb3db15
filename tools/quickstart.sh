#!/usr/bin/env bash
# Sets up (idempotent), builds `cow`, generates furnished houses of both presets and renders what
# an agent sees in each. Output under out/ (or $COW_OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
BUILD="${COW_BUILD_DIR:-build}"
OUT="${COW_OUT:-out}"
cmake -G Ninja -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD" --target cow
COW="$BUILD/tools/cow"
for preset in habitat-like robothor-like; do
  "$COW" scenes gen --preset "$preset" --split val --count 3 --out "$OUT/houses/$preset"
  "$COW" scenes stats "$OUT/houses/$preset"
  for house in "$OUT/houses/$preset"/*.json; do
    name=$(basename "$house" .json)
    "$COW" render "$house" --out "$OUT/render/$name"
  done
done
echo "houses in $OUT/houses, pictures in $OUT/render"
