// The GEMM backend (oneDNN): y = x W^T + b with weights packed once.
// Every product runs single-threaded, with primitives created for a fixed set of row counts and
// fixed tiles: oneDNN picks its kernel (and so its summation order) from the shape and the
// thread count, so fixing both makes each output row a function of its input row alone.
// Parallelism comes from running independent products (and tiles) on several threads at once.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace cow::nn {

// Element type of a GEMM input or output. bf16 values are stored as their upper 16 bits.
enum class GemmType : int32_t { kF32, kBF16 };

// Fused work after the product, in this order: the activation, then y += old y.
enum class GemmActivation : int32_t { kNone, kQuickGelu };  // quick_gelu(x) = x * sigmoid(1.702 x)

struct LinearOptions {
  GemmType input = GemmType::kF32;  // also the weights' type; accumulation is always f32
  GemmType output = GemmType::kF32;
  GemmActivation activation = GemmActivation::kNone;
  bool accumulate = false;  // y += x W^T + b (residual connections)
};

// A linear layer, weight [out, in] row-major (torch.nn.Linear), bias [out] or empty.
class PackedLinear {
 public:
  PackedLinear();
  PackedLinear(std::span<const float> weight, std::span<const float> bias, int32_t in, int32_t out,
               LinearOptions options);
  ~PackedLinear();
  PackedLinear(PackedLinear&&) noexcept;
  PackedLinear& operator=(PackedLinear&&) noexcept;

  int32_t in() const { return in_; }
  int32_t out() const { return out_; }
  const LinearOptions& options() const { return options_; }
  // A bf16 layer that multiplies in f32 (inputs and weights rounded to bf16): the CPU has no
  // row-stable bf16 kernel, or its kernel failed the row check at a prepared count.
  bool emulatesBf16() const;

  // Creates the kernel for `rows` rows (and packs the weights in its layout, shared between
  // shapes where the layouts agree). Not thread-safe; call before running in parallel.
  void prepare(int64_t rows);
  // Frees the unpacked copy of the weights once every shape is prepared (prepare() may not be
  // called after).
  void releaseSource();
  // x [rows, in] of options().input, y [rows, out] of options().output, rows row-major with
  // leading dimensions in and out. `rows` must have been prepared. f32 layers split their output
  // columns in fixed tiles, each always the same product, which idle threads share. With
  // share_rows (for a caller whose other threads would idle), a layer of one column tile runs
  // its rows in two halves on two threads where that gives every value the bits of the whole
  // product (checked when prepared); either way every value is the same.
  void run(const void* x, void* y, int64_t rows, bool share_rows = false) const;
  int32_t columnTiles() const;
  // Whether the products at each of the prepared counts `fewer` give their rows the bits those
  // rows get as the first rows of a product at the prepared count `more` (the same input rows,
  // the same old y): a caller may then run fewer rows without changing any result.
  bool rowsAgreeAcrossCounts(std::span<const int64_t> fewer, int64_t more) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int32_t in_ = 0, out_ = 0;
  LinearOptions options_;
};

// Whether bf16 PackedLinears use oneDNN's bf16 matrix products: the CPU has them (AVX-512
// BF16 / AMX, or AVX-512 with emulation inside oneDNN) and they are row-stable at some padded
// count (rowStableCount). Otherwise a bf16 PackedLinear rounds its weights and inputs to bf16
// and multiplies in f32: the same numbers up to summation order, at f32 speed, deterministic.
// Each bf16 layer also checks the row-stability of its own shapes when prepared, and is
// emulated where they fail it.
bool nativeBf16Gemm();

// The smallest row count >= `rows` at which every row of a product gets the same bits at every
// position of the batch. oneDNN's kernels treat the last rows of some row counts differently (on
// AVX2, the last one to three rows of most counts), so a batch padded to this count gives each
// row a result independent of its position. Probed once per (rows, type) on a small product
// and cached; thread-safe.
int64_t rowStableCount(int64_t rows, GemmType type);

// f32 -> bf16 (round to nearest even) and back, vectorized.
void toBfloat16(const float* in, uint16_t* out, int64_t n);
void fromBfloat16(const uint16_t* in, float* out, int64_t n);

// A product y[m, n] = x[m, k] W^T of a layer of `options` (no bias).
struct GemmShape {
  int64_t m = 0, n = 0, k = 0;
  LinearOptions options;
};

// Raw backend speed: GFLOP/s (2 m n k per product) of the layers `shapes`, each with weights of
// its own, run one after the other and again on `threads` threads, each thread with its own
// input and output (the same buffers for every layer, as the encoders reuse theirs) through
// run(), as the encoders do. One shape: the rate of that product, its weights in the cache; an
// encoder's layers in order: its rate with nothing between the products.
double measureGemmGflops(std::span<const GemmShape> shapes, int32_t threads, double seconds);

}  // namespace cow::nn
