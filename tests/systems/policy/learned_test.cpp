#include "systems/policy/learned.hpp"

#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/explore.hpp"
#include "components/map.hpp"
#include "components/observation.hpp"
#include "components/odometry.hpp"
#include "components/saliency.hpp"
#include "engine/rng.hpp"
#include "engine/threads.hpp"
#include "nn/safetensors.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;
using testing::errorOf;
using testing::TempDir;

struct Tensor {
  std::vector<int64_t> shape;
  std::vector<float> values;
};

// A network file under construction: tensors by name and the "cow_explorer" metadata.
struct NetworkSpec {
  std::string config;
  std::map<std::string, Tensor> tensors;

  void write(const fs::path& path) const {
    std::vector<nn::TensorToWrite> list;
    for (const auto& [name, t] : tensors)
      list.push_back({name, nn::DType::kF32, t.shape, t.values});
    std::map<std::string, std::string> metadata;
    if (!config.empty()) metadata["cow_explorer"] = config;
    nn::writeSafetensors(path, list, metadata);
  }
  Tensor& operator[](const std::string& name) { return tensors[name]; }
};

// The "cow_explorer" metadata: every key, as cow.learn.export writes it, `changes` applied (a
// JSON merge patch: null removes a key).
std::string withConfig(const nlohmann::json& changes) {
  nlohmann::json config = {{"backbone", "depth-cnn"},
                           {"input_size", 64},
                           {"depth_max_m", 5.0},
                           {"conv", {{32, 8, 4}, {64, 4, 2}, {32, 3, 1}}},
                           {"fc", 256},
                           {"hidden", 256},
                           {"clip_dim", 512},
                           {"actions", {1, 2, 3}}};
  config.merge_patch(changes);
  return config.dump();
}

Tensor zeros(std::vector<int64_t> shape) {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return {shape, std::vector<float>(static_cast<size_t>(n), 0.0f)};
}

Tensor random(std::vector<int64_t> shape, Rng& rng, float scale) {
  Tensor t = zeros(std::move(shape));
  for (float& v : t.values) v = scale * (2.0f * rng.uniformFloat() - 1.0f);
  return t;
}

// Every tensor of a network (fc and GRU and heads, after `features` inputs), zero.
void addHead(NetworkSpec& spec, int64_t features, int64_t fc, int64_t hidden) {
  spec["fc.weight"] = zeros({fc, features});
  spec["fc.bias"] = zeros({fc});
  spec["gru.weight_ih"] = zeros({3 * hidden, fc + kExplorerPreviousActions});
  spec["gru.weight_hh"] = zeros({3 * hidden, hidden});
  spec["gru.bias_ih"] = zeros({3 * hidden});
  spec["gru.bias_hh"] = zeros({3 * hidden});
  spec["actor.weight"] = zeros({3, hidden});
  spec["actor.bias"] = zeros({3});
  spec["critic.weight"] = zeros({1, hidden});
  spec["critic.bias"] = zeros({1});
}

// clip backbone, 2 features, fc 2, hidden 1, by hand: fc the identity; the GRU's r and z gates
// 0 (z = 0.5) and n = tanh(x0 - x1 + 0.5 [previous action == TURN_LEFT]), so
// h' = 0.5 tanh(...) + 0.5 h; logits (h', 2 h' + 0.5, -h'); value 3 h' + 0.25.
NetworkSpec analyticClip() {
  NetworkSpec spec;
  spec.config = withConfig({{"backbone", "clip"}, {"clip_dim", 2}, {"fc", 2}, {"hidden", 1}});
  addHead(spec, 2, 2, 1);
  spec["fc.weight"].values = {1, 0, 0, 1};
  // Rows r, z, n over (x0, x1, STOP, FORWARD, LEFT, RIGHT).
  spec["gru.weight_ih"].values = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, -1, 0, 0, 0.5f, 0};
  spec["actor.weight"].values = {1, 2, -1};
  spec["actor.bias"].values = {0, 0.5f, 0};
  spec["critic.weight"].values = {3};
  spec["critic.bias"].values = {0.25f};
  return spec;
}

// depth-cnn on a 4 x 4 input, one 2 x 2 convolution of stride 2 reading only its top-left
// pixel, fc the identity over the 4 outputs, hidden 4 with n_k = tanh(feature k): the hidden
// state shows the 4 sampled pixels.
NetworkSpec analyticDepth() {
  NetworkSpec spec;
  spec.config = withConfig({{"input_size", 4}, {"conv", {{1, 2, 2}}}, {"fc", 4}, {"hidden", 4}});
  spec["conv1.weight"] = zeros({1, 1, 2, 2});
  spec["conv1.weight"].values[0] = 1.0f;
  spec["conv1.bias"] = zeros({1});
  addHead(spec, 4, 4, 4);
  for (int k = 0; k < 4; ++k) {
    spec["fc.weight"].values[static_cast<size_t>(5 * k)] = 1.0f;
    spec["gru.weight_ih"].values[static_cast<size_t>((8 + k) * 8 + k)] = 1.0f;  // row n_k
  }
  return spec;
}

// A small depth-cnn with random weights, for the policy's runs.
NetworkSpec randomDepth() {
  NetworkSpec spec;
  spec.config = withConfig({{"input_size", 16},
                            {"depth_max_m", 4.0},
                            {"conv", {{4, 4, 2}, {4, 3, 2}}},
                            {"fc", 8},
                            {"hidden", 6}});
  Rng rng(7);
  spec["conv1.weight"] = random({4, 1, 4, 4}, rng, 0.5f);
  spec["conv1.bias"] = random({4}, rng, 0.1f);
  spec["conv2.weight"] = random({4, 4, 3, 3}, rng, 0.3f);
  spec["conv2.bias"] = random({4}, rng, 0.1f);
  addHead(spec, 36, 8, 6);
  for (auto& [name, t] : spec.tensors)
    if (!name.starts_with("conv"))
      t = random(t.shape, rng, name.starts_with("actor") ? 2.0f : 0.5f);
  return spec;
}

ExplorerNetwork loadSpec(const NetworkSpec& spec, const TempDir& dir, const std::string& name) {
  const fs::path path = dir.path() / name;
  spec.write(path);
  return ExplorerNetwork::load(path);
}

std::string loadError(const NetworkSpec& spec, const TempDir& dir) {
  const fs::path path = dir.path() / "bad.safetensors";
  spec.write(path);
  const std::string message = errorOf([&] { ExplorerNetwork::load(path); });
  EXPECT_NE(message.find(path.string()), std::string::npos) << message;
  return message;
}

TEST(ExplorerNetwork, LoadRefusesBadFilesNamingTheFileAndTheTensor) {
  const TempDir dir;
  NetworkSpec missing = analyticClip();
  missing.tensors.erase("gru.bias_hh");
  EXPECT_NE(loadError(missing, dir).find("tensor 'gru.bias_hh' is missing"), std::string::npos);

  NetworkSpec wrong = analyticClip();
  wrong["fc.weight"] = zeros({2, 3});
  EXPECT_NE(loadError(wrong, dir).find("tensor 'fc.weight': expected shape [2, 2], found [2, 3]"),
            std::string::npos);

  NetworkSpec extra = analyticClip();
  extra["conv1.weight"] = zeros({1});
  EXPECT_NE(loadError(extra, dir).find("tensor 'conv1.weight' is not part of the network"),
            std::string::npos);

  NetworkSpec nan = analyticClip();
  nan["critic.weight"].values[0] = std::nanf("");
  EXPECT_NE(loadError(nan, dir).find("tensor 'critic.weight' holds a non-finite value"),
            std::string::npos);

  const nlohmann::json clip = {{"backbone", "clip"}, {"clip_dim", 2}, {"fc", 2}, {"hidden", 1}};
  const auto patched = [&](const nlohmann::json& change) {
    nlohmann::json patch = clip;
    patch.merge_patch(change);
    return withConfig(patch);
  };
  const std::vector<std::pair<std::string, std::string>> bad_configs = {
      {"", "no \"cow_explorer\" metadata"},
      {"{\"backbone\": ", "malformed JSON"},
      {patched({{"backbone", "vit"}}), "unknown backbone 'vit'"},
      {withConfig({{"hidden", nullptr}}), "field cow_explorer.hidden: missing"},
      {patched({{"hidden", -3}}), "field cow_explorer.hidden"},
      {patched({{"depth_max_m", 0}}), "field cow_explorer.depth_max_m"},
      {patched({{"actions", {0, 1, 2}}}), "an explorer's actions are [1, 2, 3]"},
      {patched({{"conv", {{8, 3}}}}), "expected [out, kernel, stride]"},
      {withConfig({{"input_size", 8}}), "input_size 8 is too small for the convolutions"},
      {patched({{"layers", 3}}), "unknown key 'layers'"},
  };
  for (const auto& [config, expected] : bad_configs) {
    NetworkSpec spec = analyticClip();
    spec.config = config;
    EXPECT_NE(loadError(spec, dir).find(expected), std::string::npos) << config;
  }

  // A truncated file and a missing one.
  const fs::path good = dir.path() / "good.safetensors";
  analyticClip().write(good);
  const fs::path truncated = dir.path() / "truncated.safetensors";
  fs::copy_file(good, truncated);
  fs::resize_file(truncated, fs::file_size(good) - 8);
  std::string message = errorOf([&] { ExplorerNetwork::load(truncated); });
  EXPECT_NE(message.find(truncated.string()), std::string::npos) << message;
  message = errorOf([&] { ExplorerNetwork::load(dir.path() / "none.safetensors"); });
  EXPECT_NE(message.find("none.safetensors: file not found"), std::string::npos) << message;
}

TEST(ExplorerNetwork, ClipStepIsTheHandComputedGru) {
  const TempDir dir;
  const ExplorerNetwork net = loadSpec(analyticClip(), dir, "clip.safetensors");
  EXPECT_EQ(net.config().backbone, ExplorerBackbone::kClip);
  EXPECT_EQ(net.hiddenSize(), 1);
  ExplorerScratch scratch(net);
  std::vector<float> hidden = {0.0f};
  const std::vector<float> features = {0.8f, 0.2f};
  const auto expect = [&](const ExplorerOutput& out, double h) {
    EXPECT_NEAR(hidden[0], h, 1e-6);
    EXPECT_NEAR(out.logits[0], h, 1e-6);
    EXPECT_NEAR(out.logits[1], 2 * h + 0.5, 1e-6);
    EXPECT_NEAR(out.logits[2], -h, 1e-6);
    EXPECT_NEAR(out.value, 3 * h + 0.25, 1e-6);
  };
  const double h1 = 0.5 * std::tanh(0.6);
  expect(net.step({features}, -1, hidden, scratch), h1);
  // TURN_LEFT before: its one-hot adds 0.5 to n; the state carries half of h1.
  const double h2 = 0.5 * std::tanh(1.1) + 0.5 * h1;
  expect(net.step({features}, static_cast<int32_t>(Action::kTurnLeft), hidden, scratch), h2);
  // A negative feature is cut by the ReLU after fc: n = tanh(0 - 0.2).
  const std::vector<float> negative = {-1.0f, 0.2f};
  const double h3 = 0.5 * std::tanh(-0.2) + 0.5 * h2;
  expect(net.step({negative}, static_cast<int32_t>(Action::kMoveForward), hidden, scratch), h3);
}

TEST(ExplorerNetwork, DepthIsSampledAtPixelCentresAndClampedToTheRange) {
  const TempDir dir;
  const ExplorerNetwork net = loadSpec(analyticDepth(), dir, "depth.safetensors");
  ExplorerScratch scratch(net);
  // 8 x 12 depth: sampled rows (2i + 1) * 8 / 8 = 1, 3, 5, 7, columns (2j + 1) * 12 / 8 =
  // 1, 4, 7, 10; the convolution keeps sampled (0, 0), (0, 2), (2, 0), (2, 2): source pixels
  // (1, 1), (1, 7), (5, 1), (5, 7).
  std::vector<float> depth(8 * 12, 3.0f);
  depth[1 * 12 + 1] = 2.5f;  // 0.5 of the range
  depth[1 * 12 + 7] = 0.0f;  // nothing hit: the range
  depth[5 * 12 + 1] = 7.0f;  // beyond it: the range
  depth[5 * 12 + 7] = 1.0f;  // 0.2
  std::vector<float> hidden(4, 0.0f);
  net.step({depth, 8, 12}, -1, hidden, scratch);
  const float expected[4] = {0.5f, 1.0f, 1.0f, 0.2f};
  for (int k = 0; k < 4; ++k)
    EXPECT_NEAR(hidden[static_cast<size_t>(k)], 0.5 * std::tanh(expected[k]), 1e-6) << k;
}

TEST(ExplorerNetwork, SampleFollowsTheSoftmax) {
  const std::array<float, 3> logits = {0.0f, std::log(2.0f), std::log(5.0f)};  // 1/8, 2/8, 5/8
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.0f), 1);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.124f), 1);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.126f), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.374f), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.376f), 3);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.9999f), 3);
}

TEST(ExplorerNetwork, SampleWithForwardMaskedFollowsTheTurnsSoftmax) {
  const std::array<float, 3> logits = {std::log(5.0f), 0.0f, std::log(3.0f)};  // 5/9, 1/9, 3/9
  // Masked: TURN_LEFT 1/4, TURN_RIGHT 3/4, whatever forward's logit; unmasked as the softmax.
  for (const bool masked : {false, true}) {
    SCOPED_TRACE(masked);
    const std::array<double, 3> expected = masked
                                               ? std::array<double, 3>{0.0, 0.25, 0.75}
                                               : std::array<double, 3>{5 / 9.0, 1 / 9.0, 3 / 9.0};
    std::array<int32_t, 3> counts{};
    Rng rng(3);
    constexpr int32_t kDraws = 100000;
    for (int32_t i = 0; i < kDraws; ++i)
      ++counts[static_cast<size_t>(
          sampleNetworkAction(logits, kExplorerActions, rng.uniformFloat(), masked) - 1)];
    if (masked) {
      EXPECT_EQ(counts[0], 0);
    }
    for (size_t a = 0; a < 3; ++a)
      EXPECT_NEAR(counts[a] / static_cast<double>(kDraws), expected[a], 0.005) << a;
  }
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.249f, true), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kExplorerActions, 0.251f, true), 3);
  // Forward far above the turns: their weights do not vanish with it.
  const std::array<float, 3> forward_high = {200.0f, 0.0f, 0.0f};
  EXPECT_EQ(sampleNetworkAction(forward_high, kExplorerActions, 0.25f, true), 2);
  EXPECT_EQ(sampleNetworkAction(forward_high, kExplorerActions, 0.75f, true), 3);
}

TEST(ExplorerNetwork, NavigatorSampleCoversStop) {
  // STOP 1/10, forward 2/10, left 3/10, right 4/10; with forward masked STOP 1/8, left 3/8,
  // right 4/8.
  const std::array<float, 4> logits = {0.0f, std::log(2.0f), std::log(3.0f), std::log(4.0f)};
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.09f), 0);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.11f), 1);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.29f), 1);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.31f), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.61f), 3);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.124f, true), 0);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.126f, true), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.499f, true), 2);
  EXPECT_EQ(sampleNetworkAction(logits, kNavigatorActions, 0.501f, true), 3);
}

const MapGrid kGrid;

// A batch with the columns the learned explorer reads and writes, every slot active and
// started; slot `exploit` (if any) sees a salient cell and skips its spin, so FBE exploits.
struct Batch {
  Table table;
  LearnedExplorer explorer;
  int32_t height = 12, width = 20;

  Batch(const fs::path& network, int32_t capacity, int32_t exploit = -1)
      : table(capacity), explorer(network, FbeConfig{}, capacity) {
    table.add(kActive);
    table.add(kPolicyRng);
    table.add(kEstimatedPose);
    table.add(kMapOrigin);
    table.add(kMapOccupancy, {kGrid.size, kGrid.size});
    table.add(kMapBlocked, {blockedWords(kGrid)});
    table.add(kMapSaliency, {kGrid.size, kGrid.size});
    table.add(kMapResetRequest);
    table.add(kLocalizerFired);
    table.add(kAction);
    table.add(kDepth, {height, width});
    explorer.addColumns(table);
    for (int32_t s = 0; s < capacity; ++s) {
      table.get(kActive)[static_cast<size_t>(s)] = 1;
      table.get(kPolicyRng)[static_cast<size_t>(s)] = Rng(11, s, rng_streams::kPolicy);
      table.get(kMapOrigin)[static_cast<size_t>(s)] = Vec2f{-16.0f, -16.0f};
      explorer.reset(table, s);
    }
    if (exploit >= 0) {  // a known free room around the agent, the salient cell 3 m ahead
      const std::span<uint8_t> occupancy = table.slot(kMapOccupancy, exploit);
      for (int32_t r = 100; r <= 156; ++r)
        for (int32_t c = 100; c <= 156; ++c)
          occupancy[kGrid.index(c, r)] = static_cast<uint8_t>(MapCell::kFree);
      table.slot(kMapSaliency, exploit)[kGrid.index(128, 104)] = 1.0f;
      table.slot(kFbeSpinLeft, exploit)[0] = 0;
    }
  }
  // A frame that differs by slot and tick.
  void render(int32_t tick) {
    for (int32_t s = 0; s < table.capacity(); ++s) {
      std::span<float> d = table.slot(kDepth, s);
      for (size_t i = 0; i < d.size(); ++i)
        d[i] = std::fmod(0.37f * static_cast<float>(i) + 0.9f * static_cast<float>(s) +
                             0.21f * static_cast<float>(tick),
                         5.0f);
    }
  }
  std::vector<int32_t> run(int32_t ticks) {
    std::vector<int32_t> log;
    for (int32_t t = 0; t < ticks; ++t) {
      render(t);
      EXPECT_EQ(explorer.act(table), table.capacity());
      for (int32_t a : table.get(kAction)) log.push_back(a);
    }
    return log;
  }
};

TEST(LearnedExplorer, ExploresWithTheNetworksActionsAndLeavesExploitToFbe) {
  const TempDir dir;
  const fs::path path = dir.path() / "net.safetensors";
  randomDepth().write(path);
  Batch b(path, 4, 3);
  EXPECT_STREQ(b.explorer.name(), "learned");
  EXPECT_EQ(b.table.info(kExplorerHidden.name).slot_shape, std::vector<int64_t>{6});
  std::vector<int32_t> counts(kActionCount, 0);
  for (int32_t t = 0; t < 30; ++t) {
    b.render(t);
    b.explorer.act(b.table);
    for (int32_t s = 0; s < 3; ++s) {
      const int32_t a = b.table.get(kAction)[static_cast<size_t>(s)];
      ASSERT_NE(b.table.get(kFbeMode)[static_cast<size_t>(s)],
                static_cast<int32_t>(FbeMode::kExploit));
      ASSERT_GE(a, 1);
      ASSERT_LE(a, 3);
      ++counts[static_cast<size_t>(a)];
      EXPECT_EQ(b.table.get(kExplorerPrevAction)[static_cast<size_t>(s)], a);
      EXPECT_EQ(b.table.get(kMapResetRequest)[static_cast<size_t>(s)], 0);
    }
    EXPECT_EQ(b.table.get(kFbeMode)[3], static_cast<int32_t>(FbeMode::kExploit));
  }
  for (int32_t a = 1; a <= 3; ++a) EXPECT_GT(counts[static_cast<size_t>(a)], 0) << a;
  // The exploiting slot's state is untouched by the network.
  for (float v : b.table.slot(kExplorerHidden, 3)) EXPECT_EQ(v, 0.0f);

  // A reset zeroes the state and forgets the previous action.
  bool moved = false;
  for (float v : b.table.slot(kExplorerHidden, 1)) moved = moved || v != 0.0f;
  EXPECT_TRUE(moved);
  b.explorer.reset(b.table, 1);
  for (float v : b.table.slot(kExplorerHidden, 1)) EXPECT_EQ(v, 0.0f);
  EXPECT_EQ(b.table.get(kExplorerPrevAction)[1], -1);
}

// The network drives the exploring slot, so FBE plans no frontier path for it, though its map
// has one.
TEST(LearnedExplorer, ExploringSlotsCostNoFbePlanning) {
  const TempDir dir;
  const fs::path path = dir.path() / "net.safetensors";
  randomDepth().write(path);
  Batch b(path, 2, 1);
  const std::span<uint8_t> occupancy = b.table.slot(kMapOccupancy, 0);
  for (int32_t r = 100; r <= 156; ++r)
    for (int32_t c = 100; c <= 156; ++c)
      occupancy[kGrid.index(c, r)] = static_cast<uint8_t>(MapCell::kFree);
  b.table.slot(kFbeSpinLeft, 0)[0] = 0;
  constexpr int32_t kUntouched = 4242;
  const std::span<int32_t> fbe_path = b.table.slot(kFbePath, 0);
  std::fill(fbe_path.begin(), fbe_path.end(), kUntouched);
  for (int32_t t = 0; t < 5; ++t) {
    b.render(t);
    b.explorer.act(b.table);
    EXPECT_EQ(b.table.get(kFbeMode)[0], static_cast<int32_t>(FbeMode::kExplore));
    EXPECT_EQ(b.table.get(kFbeGoal)[0], -1);
    EXPECT_EQ(b.table.get(kFbePathLength)[0], 0);
    EXPECT_EQ(b.table.get(kFbeMode)[1], static_cast<int32_t>(FbeMode::kExploit));
    EXPECT_GT(b.table.get(kFbePathLength)[1], 0);
  }
  for (const int32_t v : fbe_path) ASSERT_EQ(v, kUntouched);
  // FBE itself would head for a frontier of that room.
  FbePolicy fbe(FbeConfig{}, 2);
  fbe.act(b.table);
  EXPECT_GE(b.table.get(kFbeGoal)[0], 0);
  EXPECT_GT(b.table.get(kFbePathLength)[0], 1);
}

// After a forward step the failure check flagged, the network's choice falls on a turn, with the
// same one draw a tick from the policy stream; an unflagged slot still steps forward.
TEST(LearnedExplorer, NoForwardStepRightAfterAFailedOne) {
  const TempDir dir;
  const fs::path path = dir.path() / "net.safetensors";
  randomDepth().write(path);
  Batch b(path, 3);
  b.table.add(kActionFailed);
  b.table.add(kExecutedAction);
  const auto forward = static_cast<int32_t>(Action::kMoveForward);
  b.table.get(kActionFailed)[0] = 1;  // slot 0: its forward step failed
  b.table.get(kExecutedAction)[0] = forward;
  b.table.get(kExecutedAction)[1] = forward;  // slot 1: it did not
  b.table.get(kActionFailed)[2] = 1;          // slot 2: flagged, but its last action a turn
  b.table.get(kExecutedAction)[2] = static_cast<int32_t>(Action::kTurnLeft);
  std::array<int32_t, 3> forwards{};
  constexpr int32_t kTicks = 60;
  for (int32_t t = 0; t < kTicks; ++t) {
    b.render(t);
    b.explorer.act(b.table);
    for (size_t s = 0; s < 3; ++s) forwards[s] += b.table.get(kAction)[s] == forward;
  }
  EXPECT_EQ(forwards[0], 0);
  EXPECT_GT(forwards[1], 0);
  EXPECT_GT(forwards[2], 0);
  // One draw a tick, masked or not.
  for (int32_t s = 0; s < 3; ++s) {
    Rng stream(11, s, rng_streams::kPolicy);
    for (int32_t t = 0; t < kTicks; ++t) stream.uniformFloat();
    EXPECT_EQ(b.table.get(kPolicyRng)[static_cast<size_t>(s)].uniformFloat(), stream.uniformFloat())
        << s;
  }
}

TEST(LearnedExplorer, SameActionsWithOneOrTwoThreadsAndAnyBatch) {
  const TempDir dir;
  const fs::path path = dir.path() / "net.safetensors";
  randomDepth().write(path);
  const auto run = [&](int32_t threads, int32_t slots) {
    ThreadLimit limit(threads);
    Batch b(path, slots);
    std::vector<int32_t> log = b.run(25);
    for (float v : b.table.get(kExplorerHidden)) log.push_back(std::bit_cast<int32_t>(v));
    return log;
  };
  const std::vector<int32_t> one = run(1, 5);
  const std::vector<int32_t> two = run(2, 5);
  EXPECT_EQ(one, two);
  const std::vector<int32_t> alone = run(2, 1);  // slot 0 alone acts as in the batch
  for (size_t t = 0; t < 25; ++t) EXPECT_EQ(alone[t], one[5 * t]) << t;
}

TEST(LearnedExplorer, ClipBackboneNeedsTheClipFeatures) {
  const TempDir dir;
  const fs::path path = dir.path() / "clip.safetensors";
  analyticClip().write(path);
  Batch b(path, 1);
  const std::string message = errorOf([&] { b.explorer.act(b.table); });
  EXPECT_NE(message.find("the clip backbone needs the CLIP image features"), std::string::npos)
      << message;
}

}  // namespace
}  // namespace cow
