#include "engine/nn/gemm.hpp"

#include <omp.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <dnnl.hpp>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/error.hpp"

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

struct GemmContext::Impl {
  dnnl::stream stream{cpuEngine()};
  std::vector<std::byte> scratch;
};

GemmContext::GemmContext() : impl_(std::make_unique<Impl>()) {}
GemmContext::~GemmContext() = default;

struct PackedLinear::Impl {
  struct Shape {
    int64_t rows = 0;
    dnnl::matmul primitive;
    size_t packed = 0;  // index into `weights`
    size_t scratch_bytes = 0;
    dnnl::memory::desc src, dst, scratch;
  };
  std::vector<float> weight;  // as given, [out, in]; packed per layout on demand
  std::vector<float> bias;
  std::vector<dnnl::memory> weights;  // packed, one per distinct layout
  std::vector<Shape> shapes;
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
  impl_->weight.assign(weight.begin(), weight.end());
  impl_->bias.assign(bias.begin(), bias.end());
}

void PackedLinear::prepare(int64_t rows) {
  COW_ASSERT(impl_ != nullptr && rows > 0);
  for (const Impl::Shape& s : impl_->shapes)
    if (s.rows == rows) return;
  using md = dnnl::memory::desc;
  using tag = dnnl::memory::format_tag;
  const OneThread one;
  const int64_t k = in_, n = out_;
  const md src(dnnl::memory::dims{rows, k}, dataType(options_.input), tag::ab);
  const md weights_any(dnnl::memory::dims{k, n}, dataType(options_.input), tag::any);
  const md bias_md = impl_->bias.empty()
                         ? md()
                         : md(dnnl::memory::dims{1, n}, dnnl::memory::data_type::f32, tag::ab);
  const md dst(dnnl::memory::dims{rows, n}, dataType(options_.output), tag::ab);
  dnnl::post_ops post;
  if (options_.activation == GemmActivation::kQuickGelu)
    post.append_eltwise(1.0f, dnnl::algorithm::eltwise_swish, 1.702f, 0.0f);
  if (options_.accumulate) post.append_sum(1.0f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(post);
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(src, weights_any, bias_md, dst), attr,
                                        cpuEngine());

  Impl::Shape shape;
  shape.rows = rows;
  shape.primitive = dnnl::matmul(pd);
  shape.scratch_bytes = pd.scratchpad_desc().get_size();
  shape.src = src;
  shape.dst = dst;
  shape.scratch = pd.scratchpad_desc();
  // Reuse a packed copy whose layout this kernel wants too.
  shape.packed = impl_->weights.size();
  for (size_t i = 0; i < impl_->weights.size(); ++i)
    if (impl_->weights[i].get_desc() == pd.weights_desc()) shape.packed = i;
  if (shape.packed == impl_->weights.size()) {
    // The weight [out, in] row-major is the [in, out] matrix in column-major order ("ba").
    const md plain(dnnl::memory::dims{k, n}, dnnl::memory::data_type::f32, tag::ba);
    dnnl::memory source(plain, cpuEngine(), impl_->weight.data());
    dnnl::memory packed(pd.weights_desc(), cpuEngine());
    dnnl::stream stream(cpuEngine());
    dnnl::reorder(source, packed).execute(stream, source, packed);
    stream.wait();
    impl_->weights.push_back(packed);
  }
  impl_->shapes.push_back(std::move(shape));
}

void PackedLinear::run(const void* x, void* y, int64_t rows, GemmContext& context) const {
  const Impl::Shape* shape = nullptr;
  for (const Impl::Shape& s : impl_->shapes)
    if (s.rows == rows) shape = &s;
  COW_ASSERT(shape != nullptr);
  const OneThread one;
  GemmContext::Impl& c = *context.impl_;
  if (c.scratch.size() < shape->scratch_bytes) c.scratch.resize(shape->scratch_bytes);
  dnnl::engine& engine = cpuEngine();
  dnnl::memory src(shape->src, engine, const_cast<void*>(x));
  dnnl::memory dst(shape->dst, engine, y);
  dnnl::memory scratch(shape->scratch, engine, c.scratch.data());
  std::unordered_map<int, dnnl::memory> args = {{DNNL_ARG_SRC, src},
                                                {DNNL_ARG_WEIGHTS, impl_->weights[shape->packed]},
                                                {DNNL_ARG_DST, dst},
                                                {DNNL_ARG_SCRATCHPAD, scratch}};
  if (!impl_->bias.empty()) {
    const dnnl::memory::desc bias_md(dnnl::memory::dims{1, out_}, dnnl::memory::data_type::f32,
                                     dnnl::memory::format_tag::ab);
    args.emplace(DNNL_ARG_BIAS, dnnl::memory(bias_md, engine, impl_->bias.data()));
  }
  shape->primitive.execute(c.stream, args);
  c.stream.wait();
}

void toBfloat16(const float* in, uint16_t* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &in[i], 4);
    // Round to nearest even; NaN stays NaN because its mantissa bits keep it above infinity.
    bits += 0x7fffu + ((bits >> 16) & 1u);
    out[i] = static_cast<uint16_t>(bits >> 16);
  }
}

void fromBfloat16(const uint16_t* in, float* out, int64_t n) {
  for (int64_t i = 0; i < n; ++i) {
    const uint32_t bits = static_cast<uint32_t>(in[i]) << 16;
    std::memcpy(&out[i], &bits, 4);
  }
}

double measureGemmGflops(int64_t m, int64_t n, int64_t k, GemmType type, int32_t threads,
                         double seconds) {
  COW_ASSERT(m > 0 && n > 0 && k > 0 && threads > 0);
  std::vector<float> weight(static_cast<size_t>(n * k));
  for (size_t i = 0; i < weight.size(); ++i)
    weight[i] = static_cast<float>(static_cast<int64_t>(i % 17) - 8) * 0.01f;
  PackedLinear linear(weight, {}, static_cast<int32_t>(k), static_cast<int32_t>(n),
                      LinearOptions{type, GemmType::kF32});
  linear.prepare(m);
  std::vector<std::vector<std::byte>> xs(threads), ys(threads);
  std::vector<std::unique_ptr<GemmContext>> contexts(threads);
  for (int32_t t = 0; t < threads; ++t) {
    xs[t].assign(static_cast<size_t>(m * k) * typeSize(type), std::byte{0x3c});
    ys[t].resize(static_cast<size_t>(m * n) * 4);
    contexts[t] = std::make_unique<GemmContext>();
  }
  std::atomic<int64_t> products{0};
  const auto start = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  tbb::parallel_for(0, threads, [&](int32_t t) {
    linear.run(xs[t].data(), ys[t].data(), m, *contexts[t]);  // warm-up
    while (elapsed() < seconds) {
      linear.run(xs[t].data(), ys[t].data(), m, *contexts[t]);
      products.fetch_add(1);
    }
  });
  const double s = elapsed();
  return 2.0 * static_cast<double>(m * n * k) * static_cast<double>(products.load()) / s * 1e-9;
}

}  // namespace cow::nn
