#include "nn/gemm.hpp"

#include <omp.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <dnnl.hpp>
#include <map>
#include <mutex>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "nn/vector_math.hpp"

namespace cow::nn {
namespace {

dnnl::engine& cpuEngine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}

// oneDNN (OpenMP build) sizes its kernels and its work split by omp_get_max_threads() of the
// calling thread, at creation and at execution; one thread everywhere keeps results fixed.
class OneThread {
 public:
  OneThread() : saved_(omp_get_max_threads()) {
    if (saved_ != 1) omp_set_num_threads(1);
  }
  ~OneThread() {
    if (saved_ != 1) omp_set_num_threads(saved_);
  }
  OneThread(const OneThread&) = delete;
  OneThread& operator=(const OneThread&) = delete;

 private:
  int saved_;
};

dnnl::memory::data_type dataType(GemmType type) {
  return type == GemmType::kBF16 ? dnnl::memory::data_type::bf16 : dnnl::memory::data_type::f32;
}

size_t typeSize(GemmType type) { return type == GemmType::kBF16 ? 2 : 4; }

}  // namespace

namespace {

// Set while nativeBf16Gemm() probes the native kernels: the layers it builds must not ask it.
thread_local bool probing_native_bf16 = false;
// Set while rowsAreStable() checks a layer: its prepare() must not check (and emulate) first.
thread_local bool checking_rows = false;

bool rowsAreStable(int64_t rows, GemmType type, int32_t in, int32_t out);
bool rowsKeepTheirBitsAtEveryPosition(const PackedLinear& linear, int64_t rows);
bool halvesMatchTheWhole(const PackedLinear& linear, int64_t rows);

bool bf16KernelExists() {
  using md = dnnl::memory::desc;
  using dims = dnnl::memory::dims;
  const auto bf16 = dnnl::memory::data_type::bf16;
  const auto f32 = dnnl::memory::data_type::f32;
  try {
    const dnnl::matmul::primitive_desc pd(
        dnnl::matmul::desc(md(dims{4, 64}, bf16, dnnl::memory::format_tag::ab),
                           md(dims{64, 64}, bf16, dnnl::memory::format_tag::any), md(),
                           md(dims{4, 64}, f32, dnnl::memory::format_tag::ab)),
        cpuEngine());
    return true;
  } catch (const dnnl::error&) {
    return false;  // no bf16 matmul kernel for this CPU (oneDNN wants AVX-512)
  }
}

}  // namespace

bool nativeBf16Gemm() {
  static const bool native = [] {
    if (!bf16KernelExists()) return false;
    // Native kernels count only where some padded row count makes them row-stable (as
    // rowStableCount needs). Each layer checks its own shapes again when it is prepared.
    probing_native_bf16 = true;
    bool stable = false;
    for (int64_t rows = 200; rows <= 248 && !stable; ++rows)
      stable = rowsAreStable(rows, GemmType::kBF16, 192, 320);
    probing_native_bf16 = false;
    return stable;
  }();
  return native;
}

namespace {

// A row of the product (in place) through the quick GELU, plus `old` (y's row before, as f32)
// where set, into y's row of `output`.
[[gnu::target_clones("arch=x86-64-v4", "default")]] void finishQuickGelu(float* row,
                                                                         const float* old, void* y,
                                                                         int64_t n,
                                                                         GemmType output) {
  for (int64_t i = 0; i < n; ++i) row[i] = quickGelu(row[i]);
  if (old != nullptr)
    for (int64_t i = 0; i < n; ++i) row[i] = old[i] + row[i];
  if (output == GemmType::kBF16)
    toBfloat16(row, static_cast<uint16_t*>(y), n);
  else
    std::memcpy(y, row, static_cast<size_t>(n) * 4);
}

// The stream and scratchpad of the thread a product runs on; with bf16 emulated, the f32
// copies of the input and of the product's output.
struct ThreadContext {
  dnnl::stream stream{cpuEngine()};
  std::vector<std::byte> scratch;
  std::vector<float> input, output, old_row;
};

ThreadContext& threadContext() {
  thread_local ThreadContext context;
  return context;
}

// Products of at least this many rows can be shared between two threads by rows.
constexpr int64_t kRowsToShare = 32;

}  // namespace

struct PackedLinear::Impl {
  // Output columns [begin, end): a product of its own, so that two threads can share one.
  struct Tile {
    int64_t begin = 0, end = 0;
    std::vector<float> weight;  // the tile's rows of the weight, [end - begin, in]
  };
  // The product of rows [row, row + rows) and one column tile.
  struct Kernel {
    dnnl::matmul primitive;
    int64_t row = 0, rows = 0;
    size_t tile = 0;
    size_t packed = 0;  // index into the tile's packed weights
    dnnl::memory::desc src, dst, bias, scratch;
  };
  struct Shape {
    int64_t rows = 0;
    std::vector<Kernel> tiles;   // all rows, one kernel per column tile
    std::vector<Kernel> halves;  // with one column tile: the rows in two, where identical
    bool halves_checked = false;
  };
  std::vector<Tile> tiles;
  std::vector<float> bias;
  std::vector<std::vector<dnnl::memory>> packed;  // per tile, one per distinct layout
  std::vector<Shape> shapes;
  bool released = false;
  // The kernel of rows [row, row + rows) and column tile `tile`.
  Kernel build(int64_t row, int64_t rows, size_t tile, int64_t in, int64_t out,
               const LinearOptions& options);
  void addShape(int64_t rows, int64_t in, int64_t out, const LinearOptions& options);
  const Shape& shapeOf(int64_t rows) const;
  // One kernel's product: rows of x [.., in] into y [.., out].
  void execute(const Kernel& kernel, const void* x, void* y, int64_t in, int64_t out,
               const LinearOptions& options) const;
  // Rounds the weights to bf16 and multiplies in f32 from now on (before any kernel is built).
  void emulateBf16();
  // bf16 without a bf16 kernel: the weights and inputs are rounded to bf16 exactly as a bf16
  // kernel reads them, and the product runs in f32 (the products of bf16 values are exact in
  // f32, so only the summation order can differ from a native kernel).
  bool emulated_bf16 = false;
};

PackedLinear::PackedLinear() = default;
PackedLinear::~PackedLinear() = default;
PackedLinear::PackedLinear(PackedLinear&&) noexcept = default;
PackedLinear& PackedLinear::operator=(PackedLinear&&) noexcept = default;

PackedLinear::PackedLinear(std::span<const float> weight, std::span<const float> bias, int32_t in,
                           int32_t out, LinearOptions options)
    : impl_(std::make_unique<Impl>()), in_(in), out_(out), options_(options) {
  COW_ASSERT(in > 0 && out > 0);
  COW_ASSERT(weight.size() == static_cast<size_t>(in) * static_cast<size_t>(out));
  COW_ASSERT(bias.empty() || bias.size() == static_cast<size_t>(out));
  if (options.input == GemmType::kBF16 && !probing_native_bf16 && !nativeBf16Gemm())
    impl_->emulated_bf16 = true;
  // Native bf16 runs whole rows: oneDNN's fastest bf16 kernels (brgemm) write only a dense
  // output, and its kernels for a strided one ran the encoders 4% slower. f32 (and emulated
  // bf16) runs in two column tiles (multiples of 64) where the layer is wide enough to be worth
  // splitting: there the strided kernels were the faster by 4%.
  const bool native_bf16 = options.input == GemmType::kBF16 && !impl_->emulated_bf16;
  const int64_t half = out >= 256 && !native_bf16 ? (out / 2 + 63) / 64 * 64 : out;
  for (int64_t begin = 0; begin < out; begin += half) {
    Impl::Tile tile;
    tile.begin = begin;
    tile.end = std::min<int64_t>(out, begin + half);
    tile.weight.assign(weight.begin() + begin * in, weight.begin() + tile.end * in);
    impl_->tiles.push_back(std::move(tile));
  }
  impl_->packed.resize(impl_->tiles.size());
  impl_->bias.assign(bias.begin(), bias.end());
  if (impl_->emulated_bf16) impl_->emulateBf16();
}

void PackedLinear::Impl::emulateBf16() {
  COW_ASSERT(shapes.empty());
  emulated_bf16 = true;
  for (Tile& tile : tiles) {
    std::vector<uint16_t> rounded(tile.weight.size());
    toBfloat16(tile.weight.data(), rounded.data(), static_cast<int64_t>(rounded.size()));
    fromBfloat16(rounded.data(), tile.weight.data(), static_cast<int64_t>(rounded.size()));
  }
}

void PackedLinear::releaseSource() {
  for (Impl::Tile& tile : impl_->tiles) std::vector<float>().swap(tile.weight);
  impl_->released = true;
}

bool PackedLinear::emulatesBf16() const { return impl_->emulated_bf16; }

int32_t PackedLinear::columnTiles() const { return static_cast<int32_t>(impl_->tiles.size()); }

const PackedLinear::Impl::Shape& PackedLinear::Impl::shapeOf(int64_t rows) const {
  for (const Shape& s : shapes)
    if (s.rows == rows) return s;
  COW_ASSERT(false && "row count not prepared");
  return shapes.front();
}

void PackedLinear::prepare(int64_t rows) {
  COW_ASSERT(impl_ != nullptr && rows > 0);
  for (const Impl::Shape& s : impl_->shapes)
    if (s.rows == rows) return;
  COW_ASSERT(!impl_->released);
  impl_->addShape(rows, in_, out_, options_);
  // The probe behind nativeBf16Gemm() ran one small product; a layer's own shapes are checked
  // too, and a layer whose rows would get bits that depend on their position is emulated.
  if (options_.input == GemmType::kBF16 && !impl_->emulated_bf16 && !probing_native_bf16 &&
      !checking_rows && !rowsKeepTheirBitsAtEveryPosition(*this, rows)) {
    std::vector<int64_t> counts;
    for (const Impl::Shape& s : impl_->shapes) counts.push_back(s.rows);
    impl_->shapes.clear();
    impl_->packed.assign(impl_->tiles.size(), {});
    impl_->emulateBf16();
    for (const int64_t count : counts) impl_->addShape(count, in_, out_, options_);
  }
  // Rows are shared only where the two halves give every row the bits of the whole product
  // (every shape's halves are new after a switch to emulation).
  for (Impl::Shape& shape : impl_->shapes)
    if (!shape.halves.empty() && !shape.halves_checked) {
      if (!halvesMatchTheWhole(*this, shape.rows)) shape.halves.clear();
      shape.halves_checked = true;
    }
}

void PackedLinear::Impl::addShape(int64_t rows, int64_t in, int64_t out,
                                  const LinearOptions& options) {
  Shape shape;
  shape.rows = rows;
  for (size_t t = 0; t < tiles.size(); ++t)
    shape.tiles.push_back(build(0, rows, t, in, out, options));
  if (tiles.size() == 1 && rows >= kRowsToShare) {
    const int64_t first = (rows + 1) / 2;
    shape.halves.push_back(build(0, first, 0, in, out, options));
    shape.halves.push_back(build(first, rows - first, 0, in, out, options));
  }
  shapes.push_back(std::move(shape));
}

PackedLinear::Impl::Kernel PackedLinear::Impl::build(int64_t row, int64_t rows, size_t t,
                                                     int64_t in, int64_t out,
                                                     const LinearOptions& options) {
  using md = dnnl::memory::desc;
  using tag = dnnl::memory::format_tag;
  using dims = dnnl::memory::dims;
  const OneThread one;
  const int64_t k = in, n = out;
  dnnl::post_ops post;
  // The quick GELU (and the sum after it) run on the tile after the product (finishQuickGelu):
  // oneDNN's fused swish cost the MLP's first layer 8% (f32) to 12% (bf16) of its time.
  const bool finished_after = options.activation == GemmActivation::kQuickGelu;
  if (options.accumulate && !finished_after) post.append_sum(1.0f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(post);
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  const bool emulated = emulated_bf16;
  const GemmType input = emulated ? GemmType::kF32 : options.input;
  const Tile& tile = tiles[t];
  const int64_t width = tile.end - tile.begin;
  Kernel kernel;
  kernel.row = row;
  kernel.rows = rows;
  kernel.tile = t;
  kernel.src = md(dims{rows, k}, dataType(input), tag::ab);
  const md weights_any(dims{k, width}, dataType(input), tag::any);
  kernel.bias = bias.empty() ? md() : md(dims{1, width}, dnnl::memory::data_type::f32, dims{n, 1});
  // The tile's columns of the full output: leading dimension n (with the activation after the
  // product, or emulated with a bf16 output: an f32 tile of its own, into the output after).
  if (finished_after || (emulated && options.output == GemmType::kBF16))
    kernel.dst = md(dims{rows, width}, dnnl::memory::data_type::f32, dims{width, 1});
  else
    kernel.dst = md(dims{rows, width}, dataType(options.output), dims{n, 1});
  const dnnl::matmul::primitive_desc pd(
      dnnl::matmul::desc(kernel.src, weights_any, kernel.bias, kernel.dst), attr, cpuEngine());
  kernel.primitive = dnnl::matmul(pd);
  kernel.scratch = pd.scratchpad_desc();
  // Reuse a packed copy whose layout this kernel wants too.
  std::vector<dnnl::memory>& layouts = packed[t];
  kernel.packed = layouts.size();
  for (size_t i = 0; i < layouts.size(); ++i)
    if (layouts[i].get_desc() == pd.weights_desc()) kernel.packed = i;
  if (kernel.packed == layouts.size()) {
    // The weight [out, in] row-major is the [in, out] matrix in column-major order ("ba").
    const md plain(dims{k, width}, dnnl::memory::data_type::f32, tag::ba);
    dnnl::memory source(plain, cpuEngine(), const_cast<float*>(tile.weight.data()));
    dnnl::memory target(pd.weights_desc(), cpuEngine());
    dnnl::stream stream(cpuEngine());
    dnnl::reorder(source, target).execute(stream, source, target);
    stream.wait();
    layouts.push_back(target);
  }
  return kernel;
}

void PackedLinear::Impl::execute(const Kernel& kernel, const void* x, void* y, int64_t in,
                                 int64_t out, const LinearOptions& options) const {
  const Tile& columns = tiles[kernel.tile];
  const int64_t rows = kernel.rows;
  const OneThread one;
  ThreadContext& c = threadContext();
  if (c.scratch.size() < kernel.scratch.get_size()) c.scratch.resize(kernel.scratch.get_size());
  dnnl::engine& engine = cpuEngine();
  x = static_cast<const std::byte*>(x) + kernel.row * in * typeSize(options.input);
  std::byte* y_tile =
      static_cast<std::byte*>(y) +
      static_cast<size_t>(kernel.row * out + columns.begin) * typeSize(options.output);
  const int64_t width = columns.end - columns.begin;
  const bool gelu = options.activation == GemmActivation::kQuickGelu;
  const bool emulated_out = emulated_bf16 && options.output == GemmType::kBF16;
  const bool own_tile = gelu || emulated_out;
  if (emulated_bf16) {
    c.input.resize(static_cast<size_t>(rows * in));
    fromBfloat16(static_cast<const uint16_t*>(x), c.input.data(), rows * in);
    x = c.input.data();
  }
  if (own_tile) {
    c.output.resize(static_cast<size_t>(rows * width));
    if (options.accumulate && !gelu)
      for (int64_t r = 0; r < rows; ++r)
        fromBfloat16(reinterpret_cast<const uint16_t*>(y_tile) + r * out,
                     c.output.data() + r * width, width);
  }
  std::unordered_map<int, dnnl::memory> args = {
      {DNNL_ARG_SRC, dnnl::memory(kernel.src, engine, const_cast<void*>(x))},
      {DNNL_ARG_WEIGHTS, packed[kernel.tile][kernel.packed]},
      {DNNL_ARG_DST,
       dnnl::memory(kernel.dst, engine, own_tile ? static_cast<void*>(c.output.data()) : y_tile)},
      {DNNL_ARG_SCRATCHPAD, dnnl::memory(kernel.scratch, engine, c.scratch.data())}};
  if (!bias.empty())
    args.emplace(DNNL_ARG_BIAS, dnnl::memory(kernel.bias, engine,
                                             const_cast<float*>(bias.data()) + columns.begin));
  kernel.primitive.execute(c.stream, args);
  c.stream.wait();
  if (gelu) {
    c.old_row.resize(static_cast<size_t>(width));
    for (int64_t r = 0; r < rows; ++r) {
      std::byte* y_row = y_tile + r * out * typeSize(options.output);
      const float* old = nullptr;
      if (options.accumulate && options.output == GemmType::kBF16) {
        fromBfloat16(reinterpret_cast<const uint16_t*>(y_row), c.old_row.data(), width);
        old = c.old_row.data();
      } else if (options.accumulate) {
        old = reinterpret_cast<const float*>(y_row);
      }
      finishQuickGelu(c.output.data() + r * width, old, y_row, width, options.output);
    }
  } else if (emulated_out) {
    for (int64_t r = 0; r < rows; ++r)
      toBfloat16(c.output.data() + r * width, reinterpret_cast<uint16_t*>(y_tile) + r * out, width);
  }
}

void PackedLinear::run(const void* x, void* y, int64_t rows, bool share_rows) const {
  const Impl::Shape& shape = impl_->shapeOf(rows);
  const std::vector<Impl::Kernel>& parts =
      share_rows && !shape.halves.empty() ? shape.halves : shape.tiles;
  if (parts.size() == 1) {
    impl_->execute(parts[0], x, y, in_, out_, options_);
    return;
  }
  // Isolated: a thread waiting here must not pick up the caller's other work (which may use
  // the caller's per-thread buffers).
  tbb::this_task_arena::isolate([&] {
    tbb::parallel_for(size_t{0}, parts.size(), traced([&](size_t p) {
                        impl_->execute(parts[p], x, y, in_, out_, options_);
                      }));
  });
}

[[gnu::target_clones("arch=x86-64-v4", "default")]] void toBfloat16(const float* in, uint16_t* out,
                                                                    int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &in[i], 4);
    // Round to nearest even; a NaN keeps a mantissa bit so that it cannot round to infinity.
    const bool nan = (bits & 0x7fffffffu) > 0x7f800000u;
    const uint32_t rounded = (bits + 0x7fffu + ((bits >> 16) & 1u)) >> 16;
    out[i] = static_cast<uint16_t>(nan ? (bits >> 16) | 0x40u : rounded);
  }
}

[[gnu::target_clones("arch=x86-64-v4", "default")]] void fromBfloat16(const uint16_t* in,
                                                                      float* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const uint32_t bits = static_cast<uint32_t>(in[i]) << 16;
    std::memcpy(&out[i], &bits, 4);
  }
}

namespace {

// Random values in [-0.5, 0.5), the same sequence on every call.
std::vector<float> probeValues(size_t count, uint32_t seed) {
  std::vector<float> values(count);
  uint32_t state = seed;
  for (float& v : values) {
    state = state * 1664525u + 1013904223u;
    v = static_cast<float>(state >> 8) / 16777216.0f - 0.5f;
  }
  return values;
}

// `count` probe values (probeValues) as elements of `type`.
std::vector<std::byte> probeBytes(size_t count, uint32_t seed, GemmType type) {
  const std::vector<float> values = probeValues(count, seed);
  std::vector<std::byte> bytes(count * typeSize(type));
  if (type == GemmType::kBF16)
    toBfloat16(values.data(), reinterpret_cast<uint16_t*>(bytes.data()),
               static_cast<int64_t>(count));
  else
    std::memcpy(bytes.data(), values.data(), bytes.size());
  return bytes;
}

// Whether every row of the layer's product at `rows` rows keeps its bits one position further
// on (all rows shifted down by one, the last to the first), and so at every position.
bool rowsKeepTheirBitsAtEveryPosition(const PackedLinear& linear, int64_t rows) {
  const LinearOptions& options = linear.options();
  const size_t in = static_cast<size_t>(linear.in()), out = static_cast<size_t>(linear.out());
  const size_t in_row = in * typeSize(options.input), out_row = out * typeSize(options.output);
  const std::vector<std::byte> input = probeBytes(rows * in, 12345, options.input);
  std::vector<std::byte> shifted(input.size());
  std::memcpy(shifted.data(), input.data() + (rows - 1) * in_row, in_row);
  std::memcpy(shifted.data() + in_row, input.data(), (rows - 1) * in_row);
  std::vector<std::byte> y(static_cast<size_t>(rows) * out_row), y_shifted(y.size());
  linear.run(input.data(), y.data(), rows);
  linear.run(shifted.data(), y_shifted.data(), rows);
  for (int64_t r = 0; r < rows; ++r)
    if (std::memcmp(y.data() + r * out_row, y_shifted.data() + (r + 1) % rows * out_row, out_row) !=
        0)
      return false;
  return true;
}

// Whether the product at `rows` rows run in two row halves gives every value the bits of the
// whole product (the old y of an accumulating layer the same in both).
bool halvesMatchTheWhole(const PackedLinear& linear, int64_t rows) {
  const LinearOptions& options = linear.options();
  const size_t in = static_cast<size_t>(linear.in()), out = static_cast<size_t>(linear.out());
  const std::vector<std::byte> x = probeBytes(rows * in, 777, options.input);
  std::vector<std::byte> whole = probeBytes(rows * out, 778, options.output);
  std::vector<std::byte> halves = whole;
  linear.run(x.data(), whole.data(), rows, false);
  linear.run(x.data(), halves.data(), rows, true);
  return whole == halves;
}

// Whether, at `rows` rows, each row of a product [rows, in] x [in, out] has the same bits at
// every position.
bool rowsAreStable(int64_t rows, GemmType type, int32_t kIn, int32_t kOut) {
  const std::vector<float> weight = probeValues(static_cast<size_t>(kIn) * kOut, 54321);
  PackedLinear linear(weight, {}, kIn, kOut, LinearOptions{type, GemmType::kF32});
  checking_rows = true;
  linear.prepare(rows);
  checking_rows = false;
  return rowsKeepTheirBitsAtEveryPosition(linear, rows);
}

}  // namespace

bool PackedLinear::rowsAgreeAcrossCounts(std::span<const int64_t> fewer, int64_t more) const {
  const size_t out_row = static_cast<size_t>(out_) * typeSize(options_.output);
  const std::vector<std::byte> x = probeBytes(more * in_, 991, options_.input);
  const std::vector<std::byte> old = probeBytes(more * out_, 992, options_.output);
  std::vector<std::byte> y_more = old;
  run(x.data(), y_more.data(), more);
  for (const int64_t rows : fewer) {
    COW_ASSERT(rows <= more);
    std::vector<std::byte> y(old.begin(), old.begin() + rows * out_row);
    run(x.data(), y.data(), rows);
    if (std::memcmp(y.data(), y_more.data(), y.size()) != 0) return false;
  }
  return true;
}

int64_t rowStableCount(int64_t rows, GemmType type) {
  COW_ASSERT(rows > 0);
  static std::mutex mutex;
  static std::map<std::pair<int64_t, GemmType>, int64_t> known;
  const std::lock_guard<std::mutex> lock(mutex);
  const auto key = std::make_pair(rows, type);
  if (const auto it = known.find(key); it != known.end()) return it->second;
  // On AVX2 the next multiple of 12 rows has been stable; the search stops 48 rows further.
  for (int64_t stable = rows; stable <= rows + 48; ++stable)
    if (rowsAreStable(stable, type, 64, 64)) return known[key] = stable;
  throw Error("oneDNN", "no row count from " + std::to_string(rows) +
                            " gives row-independent products on this CPU");
}

double measureGemmGflops(std::span<const GemmShape> shapes, int32_t threads, double seconds) {
  COW_ASSERT(!shapes.empty() && threads > 0);
  std::vector<PackedLinear> layers;
  size_t x_bytes = 0, y_bytes = 0;
  double flop = 0;  // per pass over the layers
  for (const GemmShape& s : shapes) {
    COW_ASSERT(s.m > 0 && s.n > 0 && s.k > 0);
    std::vector<float> weight(static_cast<size_t>(s.n * s.k));
    for (size_t i = 0; i < weight.size(); ++i)
      weight[i] = static_cast<float>(static_cast<int64_t>(i % 17) - 8) * 0.01f;
    layers.emplace_back(weight, std::span<const float>{}, static_cast<int32_t>(s.k),
                        static_cast<int32_t>(s.n), s.options);
    layers.back().prepare(s.m);
    x_bytes = std::max(x_bytes, static_cast<size_t>(s.m * s.k) * typeSize(s.options.input));
    y_bytes = std::max(y_bytes, static_cast<size_t>(s.m * s.n) * 4);
    flop += 2.0 * static_cast<double>(s.m * s.n * s.k);
  }
  std::vector<std::vector<std::byte>> xs(threads), ys(threads);
  for (int32_t t = 0; t < threads; ++t) {
    xs[t].assign(x_bytes, std::byte{0x3c});
    ys[t].assign(y_bytes, std::byte{0});
  }
  // Passes over the layers on every thread for `seconds`; returns their count and the wall time.
  const auto runFor = [&](double duration) {
    std::atomic<int64_t> passes{0};
    const auto start = std::chrono::steady_clock::now();
    auto elapsed = [&] {
      return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    };
    tbb::parallel_for(0, threads, [&](int32_t t) {
      while (elapsed() < duration) {
        for (size_t l = 0; l < layers.size(); ++l)
          layers[l].run(xs[t].data(), ys[t].data(), shapes[l].m);
        passes.fetch_add(1);
      }
    });
    return std::make_pair(passes.load(), elapsed());
  };
  // A warm-up as long as the measurement: the first second after a model loads ran 4% slower.
  runFor(seconds);
  const auto [passes, s] = runFor(seconds);
  return flop * static_cast<double>(passes) / s * 1e-9;
}

}  // namespace cow::nn
