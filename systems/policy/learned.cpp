#include "systems/policy/learned.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string_view>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/goal.hpp"
#include "components/observation.hpp"
#include "engine/error.hpp"
#include "engine/trace.hpp"
#include "json/json.hpp"
#include "nn/safetensors.hpp"
#include "systems/clip_features.hpp"

namespace cow {
namespace {

using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMajorMap = Eigen::Map<RowMajor>;
using ConstRowMajorMap = Eigen::Map<const RowMajor>;

constexpr std::string_view kMetadataKey = "cow_explorer";
// Bounds that keep a corrupt configuration from asking for absurd buffers; every weight tensor
// must be in the file anyway, so real networks are far below them.
constexpr int64_t kMaxInputSize = 1024;
constexpr int64_t kMaxWidth = 1 << 16;
constexpr int64_t kMaxScratchFloats = int64_t{1} << 26;

std::string shapeText(std::span<const int64_t> shape) {
  std::string text = "[";
  for (size_t i = 0; i < shape.size(); ++i) text += (i == 0 ? "" : ", ") + std::to_string(shape[i]);
  return text + "]";
}

ExplorerNetworkConfig parseConfig(const std::string& text, const std::string& where) {
  const Json j = parseJson(text, where);
  const JsonFields f(j, std::string(kMetadataKey), where);
  static constexpr std::string_view kKeys[] = {"backbone", "input_size", "depth_max_m", "conv",
                                               "fc",       "hidden",     "clip_dim",    "actions",
                                               "goals",    "goal_dim",   "goal_dropout"};
  f.onlyKeys(kKeys);
  ExplorerNetworkConfig config;
  const std::string backbone = f.str("backbone");
  if (backbone == "depth-cnn") {
    config.backbone = ExplorerBackbone::kDepthCnn;
  } else if (backbone == "clip") {
    config.backbone = ExplorerBackbone::kClip;
  } else {
    f.fail("backbone", "unknown backbone '" + backbone + "' (known: depth-cnn, clip)");
  }
  const auto size = [&](const char* key, int32_t& value, int64_t hi) {
    value = static_cast<int32_t>(f.integer(key, 1, hi));
  };
  size("input_size", config.input_size, kMaxInputSize);
  size("fc", config.fc, kMaxWidth);
  size("hidden", config.hidden, kMaxWidth);
  size("clip_dim", config.clip_dim, kMaxWidth);
  config.depth_max_m = f.flt("depth_max_m");
  if (!(config.depth_max_m > 0.0f)) f.fail("depth_max_m", "must be a positive number of metres");
  const Json& layers = f.array("conv");
  for (size_t i = 0; i < layers.size(); ++i) {
    const Json& layer = layers[i];
    const std::string name = "conv[" + std::to_string(i) + "]";
    bool ok = layer.is_array() && layer.size() == 3;
    for (size_t k = 0; ok && k < 3; ++k)
      ok = layer[k].is_number_integer() && layer[k].get<int64_t>() >= 1 &&
           layer[k].get<int64_t>() <= kMaxWidth;
    if (!ok) f.fail(name, "expected [out, kernel, stride], positive integers, got " + layer.dump());
    config.conv.push_back(
        {layer[0].get<int32_t>(), layer[1].get<int32_t>(), layer[2].get<int32_t>()});
  }
  const Json& actions = f.array("actions");
  const auto are = [&actions](std::span<const int32_t> expected) {
    bool same = actions.size() == expected.size();
    for (size_t i = 0; same && i < actions.size(); ++i)
      same = actions[i].is_number_integer() && actions[i].get<int64_t>() == expected[i];
    return same;
  };
  if (are(kExplorerActions)) {
    config.actions.assign(kExplorerActions.begin(), kExplorerActions.end());
  } else if (are(kNavigatorActions)) {
    config.actions.assign(kNavigatorActions.begin(), kNavigatorActions.end());
  } else {
    f.fail("actions", "an explorer's actions are [1, 2, 3], a navigator's [0, 1, 2, 3], got " +
                          actions.dump());
  }
  // A network with goals has the three goal keys; goal_dropout only mattered in training.
  if (f.has("goals") || f.has("goal_dim") || f.has("goal_dropout")) {
    config.goals = f.strings("goals");
    for (size_t i = 0; i < config.goals.size(); ++i)
      if (config.goals[i].empty() ||
          std::find(config.goals.begin(), config.goals.begin() + static_cast<std::ptrdiff_t>(i),
                    config.goals[i]) != config.goals.begin() + static_cast<std::ptrdiff_t>(i))
        f.fail("goals", "expected distinct goal texts, got '" + config.goals[i] + "'");
    const int32_t goal_dim = static_cast<int32_t>(f.integer("goal_dim", 1, kMaxWidth));
    if (!config.goals.empty()) config.goal_dim = goal_dim;
    const double dropout = f.num("goal_dropout");
    if (!(dropout >= 0.0 && dropout < 1.0))
      f.fail("goal_dropout", "expected a probability below 1");
  }
  if (config.backbone == ExplorerBackbone::kDepthCnn) {
    int32_t side = config.input_size;
    for (const ExplorerConvLayer& layer : config.conv) {
      side = side < layer.kernel ? 0 : (side - layer.kernel) / layer.stride + 1;
      if (side < 1)
        f.fail("conv", "input_size " + std::to_string(config.input_size) +
                           " is too small for the convolutions");
    }
  }
  return config;
}

// Reads the tensors the network is made of, each checked against the shape the configuration
// gives it, and refuses any other.
class TensorReader {
 public:
  explicit TensorReader(const nn::SafetensorsFile& file) : file_(file) {}

  std::vector<float> read(const std::string& name, std::vector<int64_t> shape) {
    const std::string where = file_.path().string();
    const nn::StoredTensor* tensor = file_.find(name);
    if (tensor == nullptr)
      throw Error(where,
                  "tensor '" + name + "' is missing (expected shape " + shapeText(shape) + ")");
    if (tensor->shape != shape)
      throw Error(where, "tensor '" + name + "': expected shape " + shapeText(shape) + ", found " +
                             shapeText(tensor->shape));
    std::vector<float> values(static_cast<size_t>(tensor->elements()));
    file_.readF32(*tensor, values);
    for (float v : values)
      if (!std::isfinite(v))
        throw Error(where, "tensor '" + name + "' holds a non-finite value (NaN or infinity)");
    read_.push_back(name);
    return values;
  }

  // After every read: a tensor the configuration has no place for means the metadata describes
  // another network.
  void checkNoOthers() const {
    for (const nn::StoredTensor& tensor : file_.tensors())
      if (std::find(read_.begin(), read_.end(), tensor.name) == read_.end())
        throw Error(file_.path().string(), "tensor '" + tensor.name +
                                               "' is not part of the network the \"" +
                                               std::string(kMetadataKey) + "\" metadata describes");
  }

 private:
  const nn::SafetensorsFile& file_;
  std::vector<std::string> read_;
};

// [rows, cols] row-major -> [cols, rows] row-major.
std::vector<float> transposed(const std::vector<float>& m, int32_t rows, int32_t cols) {
  std::vector<float> t(m.size());
  for (int32_t r = 0; r < rows; ++r)
    for (int32_t c = 0; c < cols; ++c)
      t[static_cast<size_t>(c) * rows + r] = m[static_cast<size_t>(r) * cols + c];
  return t;
}

// y = bias + sum_k x[k] * weight_t[k, :]; zeros of x (ReLU outputs, one-hot) are skipped, which
// changes nothing as the weights are finite.
void addProduct(std::span<const float> x, const float* weight_t, int32_t out, float* y) {
  for (size_t k = 0; k < x.size(); ++k) {
    const float xk = x[k];
    if (xk == 0.0f) continue;
    const float* row = weight_t + k * static_cast<size_t>(out);
    for (int32_t o = 0; o < out; ++o) y[o] += xk * row[o];
  }
}

float dot(const float* a, const float* b, int32_t n) {
  float sum = 0.0f;
  for (int32_t i = 0; i < n; ++i) sum += a[i] * b[i];
  return sum;
}

float sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// torch's row (or column) for output i of `target` taken from `source`: the one holding the
// output pixel's centre.
int32_t sampledIndex(int32_t i, int32_t source, int32_t target) {
  return static_cast<int32_t>((2 * int64_t{i} + 1) * source / (2 * int64_t{target}));
}

}  // namespace

ExplorerNetwork ExplorerNetwork::load(const std::filesystem::path& path) {
  const nn::SafetensorsFile file = nn::SafetensorsFile::open(path);
  const std::string where = path.string();
  const auto metadata = file.metadata().find(std::string(kMetadataKey));
  if (metadata == file.metadata().end())
    throw Error(where, "no \"" + std::string(kMetadataKey) +
                           "\" metadata: not an explorer network (cow.learn.export writes them)");
  ExplorerNetwork net;
  net.path_ = path;
  net.config_ = parseConfig(metadata->second, where);
  net.config_json_ = metadata->second;
  const ExplorerNetworkConfig& c = net.config_;

  TensorReader reader(file);
  int64_t features = c.clip_dim;
  if (c.backbone == ExplorerBackbone::kDepthCnn) {
    int32_t channels = 1, side = c.input_size;
    for (size_t i = 0; i < c.conv.size(); ++i) {
      const ExplorerConvLayer& layer = c.conv[i];
      const std::string name = "conv" + std::to_string(i + 1);
      Conv conv;
      conv.in = channels;
      conv.out = layer.out;
      conv.kernel = layer.kernel;
      conv.stride = layer.stride;
      conv.in_side = side;
      conv.out_side = (side - layer.kernel) / layer.stride + 1;
      conv.weight =
          reader.read(name + ".weight", {layer.out, channels, layer.kernel, layer.kernel});
      conv.bias = reader.read(name + ".bias", {layer.out});
      const int64_t columns =
          int64_t{channels} * layer.kernel * layer.kernel * conv.out_side * conv.out_side;
      if (columns > kMaxScratchFloats)
        throw Error(where, name + " would need " + std::to_string(columns) +
                               " floats of work space a thread: too large a network");
      channels = layer.out;
      side = conv.out_side;
      net.convs_.push_back(std::move(conv));
    }
    features = int64_t{channels} * side * side;
  }
  const auto linear = [&](const std::string& weight, const std::string& bias, int64_t in,
                          int32_t out) {
    Linear l;
    l.in = static_cast<int32_t>(in);
    l.out = out;
    l.weight_t = transposed(reader.read(weight, {out, in}), out, l.in);
    l.bias = reader.read(bias, {out});
    return l;
  };
  net.fc_ = linear("fc.weight", "fc.bias", features, c.fc);
  if (!c.goals.empty())
    net.goal_embedding_ = reader.read("goal_embedding.weight",
                                      {static_cast<int64_t>(c.goals.size()) + 1, c.goal_dim});
  const int32_t gates = 3 * c.hidden;
  net.gru_input_ = linear("gru.weight_ih", "gru.bias_ih",
                          int64_t{c.fc} + c.goal_dim + kExplorerPreviousActions, gates);
  net.gru_hidden_ = linear("gru.weight_hh", "gru.bias_hh", c.hidden, gates);
  const auto actions = static_cast<int64_t>(c.actions.size());
  net.actor_weight_ = reader.read("actor.weight", {actions, c.hidden});
  net.actor_bias_ = reader.read("actor.bias", {actions});
  net.critic_weight_ = reader.read("critic.weight", {1, c.hidden});
  net.critic_bias_ = reader.read("critic.bias", {1})[0];
  reader.checkNoOthers();
  return net;
}

int32_t ExplorerNetwork::goalRow(const std::string& goal) const {
  const auto it = std::find(config_.goals.begin(), config_.goals.end(), goal);
  return it == config_.goals.end() ? 0 : static_cast<int32_t>(it - config_.goals.begin()) + 1;
}

ExplorerScratch::ExplorerScratch(const ExplorerNetwork& network) {
  const ExplorerNetworkConfig& c = network.config();
  size_t columns = 0, activations = 0;
  for (const ExplorerNetwork::Conv& conv : network.convs_) {
    const size_t outputs = static_cast<size_t>(conv.out_side) * conv.out_side;
    columns = std::max(columns, static_cast<size_t>(conv.in) * conv.kernel * conv.kernel * outputs);
    activations = std::max(activations, static_cast<size_t>(conv.out) * outputs);
  }
  if (c.backbone == ExplorerBackbone::kDepthCnn)
    input.resize(static_cast<size_t>(c.input_size) * c.input_size);
  this->columns.resize(columns);
  for (std::vector<float>& a : this->activations) a.resize(activations);
  features.resize(static_cast<size_t>(c.fc));
  gates_input.resize(static_cast<size_t>(3 * c.hidden));
  gates_hidden.resize(static_cast<size_t>(3 * c.hidden));
  new_hidden.resize(static_cast<size_t>(c.hidden));
}

std::span<const float> ExplorerNetwork::convolve(const ExplorerObservation& observation,
                                                 ExplorerScratch& scratch) const {
  const int32_t size = config_.input_size;
  const float max_m = config_.depth_max_m;
  COW_ASSERT(observation.height >= 1 && observation.width >= 1);
  COW_ASSERT(observation.values.size() ==
             static_cast<size_t>(observation.height) * static_cast<size_t>(observation.width));
  for (int32_t i = 0; i < size; ++i) {
    const float* row =
        observation.values.data() + static_cast<size_t>(sampledIndex(i, observation.height, size)) *
                                        static_cast<size_t>(observation.width);
    for (int32_t j = 0; j < size; ++j) {
      const float depth = row[sampledIndex(j, observation.width, size)];
      const float kept = depth > 0.0f && depth <= max_m ? depth : max_m;
      scratch.input[static_cast<size_t>(i) * size + j] = kept / max_m;
    }
  }
  const float* in = scratch.input.data();
  size_t in_size = scratch.input.size();
  for (size_t l = 0; l < convs_.size(); ++l) {
    const Conv& conv = convs_[l];
    const int32_t k = conv.kernel, s = conv.stride, side = conv.in_side, out_side = conv.out_side;
    const size_t outputs = static_cast<size_t>(out_side) * out_side;
    // im2col: row (c, ky, kx) holds that input pixel under every output position.
    float* columns = scratch.columns.data();
    for (int32_t c = 0; c < conv.in; ++c)
      for (int32_t ky = 0; ky < k; ++ky)
        for (int32_t kx = 0; kx < k; ++kx) {
          float* dst = columns + (static_cast<size_t>(c * k + ky) * k + kx) * outputs;
          for (int32_t oy = 0; oy < out_side; ++oy) {
            const float* src =
                in + (static_cast<size_t>(c) * side + static_cast<size_t>(oy * s + ky)) * side + kx;
            for (int32_t ox = 0; ox < out_side; ++ox) dst[oy * out_side + ox] = src[ox * s];
          }
        }
    float* out = scratch.activations[l % 2].data();
    const auto depth = static_cast<Eigen::Index>(conv.in) * k * k;
    const auto positions = static_cast<Eigen::Index>(outputs);
    RowMajorMap y(out, conv.out, positions);
    y.noalias() = ConstRowMajorMap(conv.weight.data(), conv.out, depth) *
                  ConstRowMajorMap(columns, depth, positions);
    y = (y.colwise() + Eigen::Map<const Eigen::VectorXf>(conv.bias.data(), conv.out))
            .cwiseMax(0.0f);
    in = out;
    in_size = static_cast<size_t>(conv.out) * outputs;
  }
  return {in, in_size};
}

ExplorerOutput ExplorerNetwork::step(const ExplorerObservation& observation,
                                     int32_t previous_action, std::span<float> hidden,
                                     ExplorerScratch& scratch) const {
  const int32_t h = config_.hidden;
  COW_ASSERT(hidden.size() == static_cast<size_t>(h));
  COW_ASSERT(previous_action >= -1 && previous_action < kExplorerPreviousActions);
  std::span<const float> x = observation.values;
  if (config_.backbone == ExplorerBackbone::kDepthCnn) {
    x = convolve(observation, scratch);
  } else {
    COW_ASSERT(x.size() == static_cast<size_t>(config_.clip_dim));
  }
  float* features = scratch.features.data();
  std::copy(fc_.bias.begin(), fc_.bias.end(), features);
  addProduct(x, fc_.weight_t.data(), fc_.out, features);
  for (float& v : scratch.features) v = std::max(v, 0.0f);

  // GRU cell: the input is [features, goal embedding, one-hot]; the one-hot adds one row of
  // the input weights.
  float* gi = scratch.gates_input.data();
  float* gh = scratch.gates_hidden.data();
  std::copy(gru_input_.bias.begin(), gru_input_.bias.end(), gi);
  addProduct(scratch.features, gru_input_.weight_t.data(), gru_input_.out, gi);
  const auto goal_dim = static_cast<size_t>(config_.goal_dim);
  if (goal_dim > 0) {
    COW_ASSERT(observation.goal_row >= 0 &&
               static_cast<size_t>(observation.goal_row) <= config_.goals.size());
    const std::span<const float> goal(
        goal_embedding_.data() + static_cast<size_t>(observation.goal_row) * goal_dim, goal_dim);
    addProduct(goal, gru_input_.weight_t.data() + static_cast<size_t>(config_.fc) * gru_input_.out,
               gru_input_.out, gi);
  }
  if (previous_action >= 0) {
    const float* row = gru_input_.weight_t.data() + (static_cast<size_t>(config_.fc) + goal_dim +
                                                     static_cast<size_t>(previous_action)) *
                                                        gru_input_.out;
    for (int32_t o = 0; o < gru_input_.out; ++o) gi[o] += row[o];
  }
  std::copy(gru_hidden_.bias.begin(), gru_hidden_.bias.end(), gh);
  addProduct(hidden, gru_hidden_.weight_t.data(), gru_hidden_.out, gh);
  float* next = scratch.new_hidden.data();
  for (int32_t i = 0; i < h; ++i) {
    const float r = sigmoid(gi[i] + gh[i]);
    const float z = sigmoid(gi[h + i] + gh[h + i]);
    const float n = std::tanh(gi[2 * h + i] + r * gh[2 * h + i]);
    next[i] = (1.0f - z) * n + z * hidden[static_cast<size_t>(i)];
  }
  std::copy(next, next + h, hidden.begin());

  ExplorerOutput output;
  for (size_t a = 0; a < config_.actions.size(); ++a)
    output.logits[a] =
        actor_bias_[a] + dot(actor_weight_.data() + a * static_cast<size_t>(h), hidden.data(), h);
  output.value = critic_bias_ + dot(critic_weight_.data(), hidden.data(), h);
  return output;
}

int32_t sampleNetworkAction(std::span<const float> logits, std::span<const int32_t> actions,
                            float u, bool forward_masked) {
  COW_ASSERT(logits.size() == actions.size() && actions.size() <= kNavigatorActions.size());
  const auto drawn = [&](size_t a) {
    return !(forward_masked && actions[a] == static_cast<int32_t>(Action::kMoveForward));
  };
  // The peak of the actions in the draw, so that a masked forward far above the others does
  // not underflow their weights.
  float peak = -std::numeric_limits<float>::infinity();
  size_t last = 0;
  for (size_t a = 0; a < logits.size(); ++a)
    if (drawn(a)) peak = std::max(peak, logits[a]), last = a;
  std::array<float, kNavigatorActions.size()> weights{};
  float total = 0.0f;
  for (size_t a = 0; a < logits.size(); ++a)
    if (drawn(a)) total += weights[a] = std::exp(logits[a] - peak);
  const float target = u * total;
  float cumulative = 0.0f;
  for (size_t a = 0; a < last; ++a) {
    cumulative += weights[a];
    if (drawn(a) && target < cumulative) return actions[a];
  }
  return actions[last];
}

LearnedExplorer::LearnedExplorer(const std::filesystem::path& network, const FbeConfig& config,
                                 int32_t capacity)
    : fbe_(config, capacity), network_(ExplorerNetwork::load(network)) {
  const int threads = tbb::this_task_arena::max_concurrency();
  for (int i = 0; i < threads; ++i) scratch_.push_back(std::make_unique<ExplorerScratch>(network_));
  slots_.reserve(static_cast<size_t>(capacity));
}

void LearnedExplorer::addColumns(Table& table) {
  fbe_.addColumns(table);
  table.add(kExplorerHidden, {network_.hiddenSize()});
  table.add(kExplorerPrevAction);
}

void LearnedExplorer::reset(Table& table, int32_t slot) {
  fbe_.reset(table, slot);
  const std::span<float> hidden = table.slot(kExplorerHidden, slot);
  std::fill(hidden.begin(), hidden.end(), 0.0f);
  table.get(kExplorerPrevAction)[static_cast<size_t>(slot)] = kNoAction;
}

void LearnedExplorer::setGoals(std::span<const std::string> goals) {
  goal_rows_.clear();
  for (const std::string& goal : goals) goal_rows_.push_back(network_.goalRow(goal));
}

int64_t LearnedExplorer::act(Table& table) {
  const bool depth_cnn = network_.config().backbone == ExplorerBackbone::kDepthCnn;
  const ColumnKey<float> observed = depth_cnn ? kDepth : kClipFeatures;
  if (!table.has(observed.name))
    throw Error(network_.path().string(),
                depth_cnn ? "the depth-cnn backbone needs the depth image, which this run does "
                            "not render"
                          : "the clip backbone needs the CLIP image features, which this run "
                            "does not compute");
  const std::vector<int64_t>& shape = table.info(observed.name).slot_shape;
  ExplorerObservation frame;
  if (depth_cnn) {
    COW_ASSERT(shape.size() == 2);
    frame.height = static_cast<int32_t>(shape[0]);
    frame.width = static_cast<int32_t>(shape[1]);
  } else if (shape != std::vector<int64_t>{network_.config().clip_dim}) {
    throw Error(network_.path().string(),
                "the network takes " + std::to_string(network_.config().clip_dim) +
                    " CLIP features, the run's CLIP model gives " + shapeText(shape));
  }

  const std::span<const int32_t> active = table.get(kActive);
  int64_t processed = 0;
  if (network_.navigator()) {  // no exploit: the network drives every slot to its STOP
    collectActiveSlots(active, slots_);
    processed = static_cast<int64_t>(slots_.size());
  } else {
    processed = fbe_.exploit(table, slots_);
  }
  const std::span<int32_t> action = table.get(kAction);

  const Table& read = table;
  const std::span<const float> observations = read.get(observed);
  const std::span<float> hidden = table.get(kExplorerHidden);
  const std::span<int32_t> previous = table.get(kExplorerPrevAction);
  const std::span<Rng> rng = table.get(kPolicyRng);
  const ForwardFailures forward_failed(table);
  const bool goals = !network_.config().goals.empty();
  const std::span<const int32_t> goal_index =
      goals ? read.get(kGoalIndex) : std::span<const int32_t>{};
  if (goals && goal_rows_.empty())
    throw Error(network_.path().string(), "a navigator needs the run's goal texts");
  const std::span<const int32_t> network_actions = network_.config().actions;
  const auto per_slot = observations.size() / action.size();
  const auto hidden_size = static_cast<size_t>(network_.hiddenSize());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, slots_.size(), 1),
                    traced([&](const tbb::blocked_range<size_t>& r) {
                      const int thread = tbb::this_task_arena::current_thread_index();
                      COW_ASSERT(thread >= 0 && static_cast<size_t>(thread) < scratch_.size());
                      ExplorerScratch& scratch = *scratch_[static_cast<size_t>(thread)];
                      ExplorerObservation slot_frame = frame;
                      for (size_t i = r.begin(); i != r.end(); ++i) {
                        const auto s = static_cast<size_t>(slots_[i]);
                        slot_frame.values = observations.subspan(s * per_slot, per_slot);
                        if (goals)
                          slot_frame.goal_row = goal_rows_[static_cast<size_t>(goal_index[s])];
                        const ExplorerOutput out =
                            network_.step(slot_frame, previous[s],
                                          hidden.subspan(s * hidden_size, hidden_size), scratch);
                        action[s] = sampleNetworkAction(
                            std::span(out.logits).first(network_actions.size()), network_actions,
                            rng[s].uniformFloat(), forward_failed(s));
                      }
                    }));
  // What the slot does this tick, exploit included, is the next tick's previous action.
  for (size_t s = 0; s < action.size(); ++s)
    if (active[s] != 0) previous[s] = action[s];
  return processed;
}

}  // namespace cow
