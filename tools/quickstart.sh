#!/usr/bin/env bash
# Sets up (idempotent), builds `cow`, evaluates the oracle CLIP-on-Wheels navigator (frontier
# exploration + ground-truth localizer) on the built-in benchmark of both presets, and renders
# what an agent sees in a few generated houses. Output under out/ (or $COW_OUT).
set -euo pipefail
cd "$(dirname "$0")/.."
./tools/setup.sh
BUILD="${COW_BUILD_DIR:-build}"
OUT="${COW_OUT:-out}"
cmake -G Ninja -S . -B "$BUILD" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$BUILD" --target cow
COW="$BUILD/tools/cow"
for preset in habitat-like robothor-like; do
  "$COW" scenes gen --preset "$preset" --split val --count 2 --out "$OUT/houses/$preset"
  for house in "$OUT/houses/$preset"/*.json; do
    "$COW" render "$house" --out "$OUT/render/$(basename "$house" .json)" >/dev/null
  done
done
for preset in habitat-like robothor-like; do
  rm -rf "$OUT/eval/$preset"
  # Videos of the first four episodes, linked from the run's report.html.
  "$COW" eval --preset "$preset" --video 4 --out "$OUT/eval/$preset"
done
# The CLIP localizers need real CLIP weights, which only tools/get-clip-weights downloads.
WEIGHTS="${COW_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/cow}/clip/openai-clip-vit-base-patch32.safetensors"
if [ -f "$WEIGHTS" ]; then
  frame="$(ls "$OUT"/render/habitat-like_*_rgb.png | head -1)"
  for method in gradcam patch lang; do
    "$COW" clip saliency "$frame" --text "a chair" --method "$method" --out "$OUT/render/saliency_$method.png"
  done
  rm -rf "$OUT/eval/habitat-like-clip-gradcam"
  "$COW" eval --preset habitat-like --localizer clip-gradcam --limit 30 --out "$OUT/eval/habitat-like-clip-gradcam"
else
  echo "no CLIP weights at $WEIGHTS: the CLIP localizers were not run (tools/get-clip-weights fetches them)"
fi
echo "runs in $OUT/eval (report.html, summary.md, episodes.jsonl, videos/), pictures in $OUT/render"
