// CLIP encoder throughput on ViT-B/32 with random weights: images/s against batch size in f32
// and bf16, the GEMM backend's raw GFLOP/s on a representative shape in the same run (so the
// model's efficiency is a ratio) and each encoder product's over it, Grad-CAM time over forward
// time, and texts/s. Prints one JSON line per measurement; bench/clip_torch.py prints the same
// fields for torch. Usage: bench_clip [--batches 1,16,64,256] [--threads N] [--precision
// f32|bf16|both] [--seconds S]
//        bench_clip --write-weights FILE   (the random ViT-B/32 as a Hugging Face safetensors file,
//                                           for timing cow eval and cow localize-bench end to end)
#include <time.h>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string_view>
#include <vector>

#include "bench/bench_util.hpp"
#include "engine/threads.hpp"
#include "nn/clip_model.hpp"
#include "nn/clip_weights.hpp"
#include "nn/gemm.hpp"

namespace {

using cow::nn::ClipArchitecture;
using cow::nn::ClipModel;
using cow::nn::Precision;

// 2 x multiply-adds of one image through the vision tower (patch embedding, blocks).
double imageFlops(const ClipArchitecture& a) {
  const double t = a.visionTokens(), w = a.vision_width, g = a.grid() * a.grid();
  const double patch = 2.0 * g * 3.0 * a.patch_size * a.patch_size * w;
  const double block = 2.0 * t * w * (3 * w + w + 8 * w) + 4.0 * t * t * w;
  return patch + a.vision_layers * block;
}

const char* precisionName(Precision p) { return p == Precision::kBF16 ? "bf16" : "f32"; }

// CPU seconds of the whole process (all threads): on a machine shared with other work this
// counts only the time the benchmark actually ran.
double cpuNow() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Timing {
  double wall = 0, cpu = 0;  // seconds per call
};

// Runs `call` until `seconds` have passed (at least once).
template <typename F>
Timing timePerCall(double seconds, F&& call) {
  int64_t calls = 0;
  const double t0 = cow::bench::now(), c0 = cpuNow();
  double elapsed = 0;
  while (calls == 0 || elapsed < seconds) {
    call();
    ++calls;
    elapsed = cow::bench::now() - t0;
  }
  return {elapsed / static_cast<double>(calls), (cpuNow() - c0) / static_cast<double>(calls)};
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cow;
  std::vector<int32_t> batches = {1, 16, 64, 256};
  int32_t threads = 0;
  double seconds = 2.0;
  std::vector<Precision> precisions = {Precision::kF32, Precision::kBF16};
  for (int i = 1; i < argc; ++i) {
    const bool has_value = i + 1 < argc;
    if (std::strcmp(argv[i], "--batches") == 0 && has_value) {
      const auto parsed = bench::parseBatchList("bench_clip", argv[++i]);
      if (!parsed) return 2;
      batches = *parsed;
    } else if (std::strcmp(argv[i], "--threads") == 0 && has_value) {
      threads = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--precision") == 0 && has_value) {
      const std::string_view v = argv[++i];
      if (v != "f32" && v != "bf16" && v != "both") {
        std::fprintf(stderr, "bench_clip: --precision is f32, bf16 or both\n");
        return 2;
      }
      if (v != "both") precisions = {v == "bf16" ? Precision::kBF16 : Precision::kF32};
    } else if (std::strcmp(argv[i], "--seconds") == 0 && has_value) {
      seconds = std::atof(argv[++i]);
    } else if (std::strcmp(argv[i], "--write-weights") == 0 && has_value) {
      nn::saveClipWeights(nn::randomClipWeights(nn::vitB32(), 1), nn::ClipLayout::kHuggingFace,
                          nn::DType::kF32, argv[++i]);
      return 0;
    } else {
      std::fprintf(stderr,
                   "usage: bench_clip [--batches 1,16,64,256] [--threads N] [--precision "
                   "f32|bf16|both] [--seconds S]\n");
      return 2;
    }
  }
  const ThreadLimit limit(threads);
  const int32_t used_threads = limit.threads();
  const ClipArchitecture arch = nn::vitB32();
  const double t_weights = bench::now();
  const nn::ClipWeights weights = nn::randomClipWeights(arch, 1);
  const double weights_s = bench::now() - t_weights;
  const double flops = imageFlops(arch);
  std::printf(
      "{\"bench\":\"clip_setup\",\"backend\":\"cow\",\"model\":\"%s\",\"threads\":%d,"
      "\"image_gflop\":%.3f,\"random_weights_s\":%.2f}\n",
      arch.describe().c_str(), used_threads, flops * 1e-9, weights_s);
  std::fflush(stdout);

  // fc1 of one encoder chunk (4 images of 50 tokens), the largest share of the work, run as
  // the encoder runs it (f32 in two column tiles, bf16 in whole rows; one product per thread).
  const int64_t gm = 4 * arch.visionTokens(), gn = 4 * arch.vision_width, gk = arch.vision_width;
  const int64_t max_batch = *std::max_element(batches.begin(), batches.end());
  const int64_t size = arch.image_size, e = arch.embed_dim;
  std::vector<float> pixels(static_cast<size_t>(max_batch * 3 * size * size));
  std::mt19937 rng(5);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (float& p : pixels) p = normal(rng);
  std::vector<float> features(static_cast<size_t>(max_batch * e));

  for (const Precision precision : precisions) {
    const char* name = precisionName(precision);
    const nn::GemmType type =
        precision == Precision::kBF16 ? nn::GemmType::kBF16 : nn::GemmType::kF32;
    const nn::GemmShape bound_shape{gm, gn, gk, {type, nn::GemmType::kF32}};
    const double gemm_gflops = nn::measureGemmGflops({&bound_shape, 1}, used_threads, 1.0);
    std::printf(
        "{\"bench\":\"clip_gemm\",\"backend\":\"cow\",\"precision\":\"%s\",\"m\":%lld,"
        "\"n\":%lld,\"k\":%lld,\"threads\":%d,\"gflops\":%.1f,\"kernels\":\"%s\"}\n",
        name, static_cast<long long>(gm), static_cast<long long>(gn), static_cast<long long>(gk),
        used_threads, gemm_gflops,
        precision == Precision::kBF16 && !nn::nativeBf16Gemm() ? "f32 (bf16 emulated)" : name);
    std::fflush(stdout);
    // Each product of the image encoder as the encoder runs it (activation, residual sum, output
    // type), over the bound above: where the products themselves fall short of it.
    struct Layer {
      const char* name;
      nn::GemmShape shape;
    };
    const int64_t w = arch.vision_width, patches = 4 * arch.grid() * arch.grid();
    const nn::GemmType f32 = nn::GemmType::kF32;
    const Layer layers[] = {
        {"qkv", {gm, 3 * w, w, {type, f32}}},
        {"out", {gm, w, w, {type, f32, nn::GemmActivation::kNone, true}}},
        {"fc1", {gm, 4 * w, w, {type, type, nn::GemmActivation::kQuickGelu}}},
        {"fc2", {gm, w, 4 * w, {type, f32, nn::GemmActivation::kNone, true}}},
        {"patch_embed", {patches, w, 3 * arch.patch_size * arch.patch_size, {type, f32}}}};
    for (const Layer& layer : layers) {
      const double gflops = nn::measureGemmGflops({&layer.shape, 1}, used_threads, 0.5);
      std::printf(
          "{\"bench\":\"clip_gemm_layer\",\"backend\":\"cow\",\"precision\":\"%s\","
          "\"layer\":\"%s\",\"m\":%lld,\"n\":%lld,\"k\":%lld,\"gflops\":%.1f,"
          "\"over_bound\":%.3f}\n",
          name, layer.name, static_cast<long long>(layer.shape.m),
          static_cast<long long>(layer.shape.n), static_cast<long long>(layer.shape.k), gflops,
          gflops / gemm_gflops);
    }
    // The image encoder's products alone, in its order (the patch embedding, then each block's
    // four, every layer with weights of its own, fc1 without its GELU): the rate the encoder
    // would reach if attention, layer norms, the GELU and conversions took no time.
    const Layer& patch_embed = layers[4];
    std::vector<nn::GemmShape> sequence = {patch_embed.shape};
    for (int32_t block = 0; block < arch.vision_layers; ++block)
      for (const Layer* layer = layers; layer != &patch_embed; ++layer) {
        sequence.push_back(layer->shape);
        sequence.back().options.activation = nn::GemmActivation::kNone;
      }
    const double sequence_gflops = nn::measureGemmGflops(sequence, used_threads, 2.0);
    std::printf(
        "{\"bench\":\"clip_gemm_sequence\",\"backend\":\"cow\",\"precision\":\"%s\","
        "\"layers\":%zu,\"gflops\":%.1f,\"over_bound\":%.3f}\n",
        name, sequence.size(), sequence_gflops, sequence_gflops / gemm_gflops);
    std::fflush(stdout);

    const double t_pack = bench::now();
    ClipModel model(weights, {precision});
    const double pack_s = bench::now() - t_pack;
    // Warm-up: every thread's workspace, once.
    const int64_t warm = std::min<int64_t>(max_batch, 8 * used_threads);
    model.encodeImages(std::span(pixels).first(warm * 3 * size * size), warm,
                       std::span(features).first(warm * e));
    for (const int32_t batch : batches) {
      const auto in = std::span(pixels).first(static_cast<size_t>(batch * 3 * size * size));
      const auto out = std::span(features).first(static_cast<size_t>(batch * e));
      const Timing per_call = timePerCall(seconds, [&] { model.encodeImages(in, batch, out); });
      const double ips = batch / per_call.wall;
      // Per CPU-second of one thread: steadier than wall time when other work shares the cores.
      const double ips_cpu = batch / per_call.cpu;
      std::printf(
          "{\"bench\":\"clip_images\",\"backend\":\"cow\",\"precision\":\"%s\",\"batch\":%d,"
          "\"images_per_s\":%.2f,\"gflops\":%.1f,\"efficiency\":%.3f,"
          "\"images_per_thread_cpu_s\":%.2f,\"pack_s\":%.2f}\n",
          name, batch, ips, ips * flops * 1e-9, ips * flops * 1e-9 / gemm_gflops, ips_cpu, pack_s);
      std::fflush(stdout);
    }

    // Grad-CAM against the forward on the same images, alternated so load hits both alike.
    const int64_t gb = std::min<int64_t>(max_batch, 32);
    const auto in = std::span(pixels).first(static_cast<size_t>(gb * 3 * size * size));
    const auto out = std::span(features).first(static_cast<size_t>(gb * e));
    std::vector<float> text(static_cast<size_t>(gb * e), 1.0f / std::sqrt(static_cast<float>(e)));
    std::vector<float> relevance(static_cast<size_t>(gb * arch.grid() * arch.grid())),
        scores(static_cast<size_t>(gb)), gfeatures(static_cast<size_t>(gb * e));
    double forward_s = 0, gradcam_s = 0;
    for (int rep = 0; rep < 3; ++rep) {
      // CPU time: both use every thread, and load from other work then cancels out.
      forward_s += timePerCall(seconds / 6, [&] { model.encodeImages(in, gb, out); }).cpu;
      gradcam_s += timePerCall(seconds / 6, [&] {
                     model.gradCam(in, gb, text, relevance, scores, gfeatures);
                   }).cpu;
    }
    std::printf(
        "{\"bench\":\"clip_gradcam\",\"backend\":\"cow\",\"precision\":\"%s\",\"batch\":%lld,"
        "\"forward_cpu_s\":%.4f,\"gradcam_cpu_s\":%.4f,\"gradcam_over_forward\":%.3f}\n",
        name, static_cast<long long>(gb), forward_s / 3, gradcam_s / 3, gradcam_s / forward_s);
    std::fflush(stdout);

    // Texts of 5 to 20 tokens, as prompt templates filled with a category make.
    const int64_t nt = 64, ctx = arch.context_length;
    std::vector<int32_t> tokens(static_cast<size_t>(nt * ctx), 0);
    for (int64_t t = 0; t < nt; ++t) {
      const int64_t len = 5 + t % 16;
      tokens[t * ctx] = 49406;
      for (int64_t i = 1; i + 1 < len; ++i) tokens[t * ctx + i] = 320 + (t * 31 + i * 7) % 40000;
      tokens[t * ctx + len - 1] = 49407;
    }
    std::vector<float> tfeatures(static_cast<size_t>(nt * e));
    model.encodeText(tokens, nt, tfeatures);
    const double text_s =
        timePerCall(seconds, [&] { model.encodeText(tokens, nt, tfeatures); }).wall;
    std::printf(
        "{\"bench\":\"clip_text\",\"backend\":\"cow\",\"precision\":\"%s\",\"batch\":%lld,"
        "\"tokens\":\"5-20\",\"texts_per_s\":%.1f}\n",
        name, static_cast<long long>(nt), nt / text_s);
    std::fflush(stdout);
  }
  return 0;
}
