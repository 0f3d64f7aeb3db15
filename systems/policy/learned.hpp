// The learned explorer: a recurrent actor-critic network trained with PPO (python/cow/learn/),
// run in the tick from the safetensors file python/cow/learn/export.py writes. The definitions in
// python/cow/learn/network.py are the reference; this is the same network, step by step:
// - backbone depth-cnn: the depth image sampled to input_size x input_size at the output pixels'
//   centres, no hit or beyond depth_max_m read as depth_max_m, divided by it; convolutions with
//   ReLU (no padding), flattened channel-major, `fc` and ReLU;
// - backbone clip: the CLIP image features (kClipFeatures), `fc` and ReLU;
// - a navigator's (a network with `goals`, EmbCLIP's layout) goal embedding: row i + 1 of
//   goal_embedding for goals[i], row 0 for a goal it was not trained on;
// - the features, the goal embedding and the previous action's one-hot (all 0 for none) into a
//   GRU cell (torch's gates r, z, n);
// - `actor`: logits over the network's actions (an explorer's MOVE_FORWARD, TURN_LEFT,
//   TURN_RIGHT; a navigator's STOP first); `critic`: the state's value.
// Every slot is computed alone in a fixed order, so its result depends neither on the batch nor
// on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "engine/table.hpp"
#include "systems/policy/fbe.hpp"
#include "systems/policy/policy.hpp"

namespace cow {

enum class ExplorerBackbone : int32_t { kDepthCnn, kClip };

struct ExplorerConvLayer {
  int32_t out = 0, kernel = 0, stride = 0;
};

// The network's shape: the file's "cow_explorer" metadata (every key of network.py's
// network_config, as cow.learn.export writes it).
struct ExplorerNetworkConfig {
  ExplorerBackbone backbone = ExplorerBackbone::kDepthCnn;
  int32_t input_size = 0;
  float depth_max_m = 0.0f;
  std::vector<ExplorerConvLayer> conv;
  int32_t fc = 0;
  int32_t hidden = 0;
  int32_t clip_dim = 0;
  std::vector<int32_t> actions;    // kExplorerActions or kNavigatorActions
  std::vector<std::string> goals;  // a navigator's goal texts; empty: no goal input
  int32_t goal_dim = 0;            // the goal embedding's width (0 without goals)
};

// An explorer's actor outputs these engine actions (it never stops; CoW's exploit does) ...
inline constexpr std::array<int32_t, 3> kExplorerActions = {1, 2, 3};
// ... a navigator's these: it drives the whole episode and ends it by STOP.
inline constexpr std::array<int32_t, 4> kNavigatorActions = {0, 1, 2, 3};
// The previous action's one-hot covers every engine action, STOP included.
inline constexpr int32_t kExplorerPreviousActions = 4;

struct ExplorerOutput {
  std::array<float, kNavigatorActions.size()> logits{};  // the first config().actions.size()
  float value = 0.0f;
};

// One slot's observation: depth [height, width] metres (0: nothing hit) for depth-cnn, the CLIP
// features [clip_dim] for clip (height and width unused); a navigator's goal embedding row.
struct ExplorerObservation {
  std::span<const float> values;
  int32_t height = 0;
  int32_t width = 0;
  int32_t goal_row = 0;
};

class ExplorerScratch;

class ExplorerNetwork {
 public:
  // Reads and checks the whole file: the metadata, every tensor's presence and shape (and no
  // tensor the metadata does not describe), finite weights. Throws cow::Error(path, ...).
  static ExplorerNetwork load(const std::filesystem::path& path);

  const std::filesystem::path& path() const { return path_; }
  const ExplorerNetworkConfig& config() const { return config_; }
  const std::string& configJson() const { return config_json_; }
  int32_t hiddenSize() const { return config_.hidden; }
  bool navigator() const { return config_.actions.front() == 0; }
  // The embedding row of a goal text: i + 1 for goals[i], 0 for any other.
  int32_t goalRow(const std::string& goal) const;

  // One slot's tick: previous_action is an engine action, -1 for none (an episode's start);
  // `hidden` [hidden] is the GRU state in and the new state out (zero it at an episode's start).
  // Allocation-free; `scratch` must not be shared between threads running at once.
  ExplorerOutput step(const ExplorerObservation& observation, int32_t previous_action,
                      std::span<float> hidden, ExplorerScratch& scratch) const;

 private:
  friend class ExplorerScratch;
  // A convolution as a product: weight [out, in * kernel^2] (torch's order), over the im2col
  // columns [in * kernel^2, out_side^2].
  struct Conv {
    std::vector<float> weight, bias;
    int32_t in = 0, out = 0, kernel = 0, stride = 0, in_side = 0, out_side = 0;
  };
  // A linear layer stored transposed, [in, out], so that a product is a sum of rows.
  struct Linear {
    std::vector<float> weight_t, bias;
    int32_t in = 0, out = 0;
  };

  ExplorerNetwork() = default;
  // The depth image sampled and scaled into scratch.input, then the convolutions; returns the
  // flattened features.
  std::span<const float> convolve(const ExplorerObservation& observation,
                                  ExplorerScratch& scratch) const;

  std::filesystem::path path_;
  ExplorerNetworkConfig config_;
  std::string config_json_;
  std::vector<Conv> convs_;
  Linear fc_, gru_input_, gru_hidden_;
  std::vector<float> goal_embedding_;                             // [goals + 1, goal_dim]
  std::vector<float> actor_weight_, actor_bias_, critic_weight_;  // [actions, hidden], [hidden]
  float critic_bias_ = 0.0f;
};

// Buffers for one thread's steps, sized for one network once.
class ExplorerScratch {
 public:
  explicit ExplorerScratch(const ExplorerNetwork& network);

 private:
  friend class ExplorerNetwork;
  std::vector<float> input, columns, activations[2], features, gates_input, gates_hidden,
      new_hidden;
};

// [hidden] float32: the GRU state the explorer carries between ticks.
inline constexpr ColumnKey<float> kExplorerHidden{"explorer_hidden"};
// The action the slot took on its last tick (an Action value), -1 at an episode's start.
inline constexpr ColumnKey<int32_t> kExplorerPrevAction{"explorer_prev_action"};

// The learned explorer behind the Policy interface, for `capacity` slots: the network's action
// (sampled from its softmax with kPolicyRng, one draw a tick; after a forward step the failure
// check flagged, ForwardFailures, from the softmax over the other actions) until the localizer
// fires, then CoW's exploit exactly as FBE runs it (as RandomExplorer: FbePolicy::exploit
// decides every slot's mode and exploits; the network runs on the rest, which request no map
// reset). A navigator's network acts on every slot from start to STOP, the localizer unused.
// Backbone depth-cnn reads kDepth, clip reads kClipFeatures (cow::Error when the table has
// none); a navigator reads kGoalIndex.
class LearnedExplorer final : public Policy {
 public:
  LearnedExplorer(const std::filesystem::path& network, const FbeConfig& config, int32_t capacity);
  const char* name() const override { return "learned"; }
  void addColumns(Table& table) override;
  void reset(Table& table, int32_t slot) override;
  void setGoals(std::span<const std::string> goals) override;
  int64_t act(Table& table) override;
  bool readsClipFeatures() const override {
    return network_.config().backbone == ExplorerBackbone::kClip;
  }

  const ExplorerNetwork& network() const { return network_; }

 private:
  FbePolicy fbe_;
  ExplorerNetwork network_;
  std::vector<std::unique_ptr<ExplorerScratch>> scratch_;  // by TBB thread index in the arena
  std::vector<int32_t> slots_;                             // this tick's exploring slots
  std::vector<int32_t> goal_rows_;                         // by kGoalIndex
};

// The engine action for uniform draw u in [0, 1) from softmax(logits) over `actions` (logits[i]
// is actions[i]'s): the first whose cumulative probability exceeds u. With forward_masked,
// MOVE_FORWARD has probability 0 and the others their softmax renormalized.
int32_t sampleNetworkAction(std::span<const float> logits, std::span<const int32_t> actions,
                            float u, bool forward_masked = false);

}  // namespace cow
