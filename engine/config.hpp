// Every value a run uses, starting from a named preset (habitat-like, robothor-like,
// challenge-2021, sh3d-examples). A run directory's config.json is toJson() of this; `--set
// key=value` overrides go through applyOverride(). Units: metres, degrees (converted to radians by
// users).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

namespace cow {

// What happens when a MOVE_FORWARD hits an obstacle: habitat slides along it, RoboTHOR stays put.
enum class CollisionMode : int32_t { kSlide = 0, kFail = 1 };
// Noise added to the executed action: none, or RoboTHOR's LoCoBot-like Gaussian noise.
enum class ActuationNoise : int32_t { kNone = 0, kRobothor = 1 };
// Where the agent believes it is (kEstimatedPose): dead reckoning from the intended actions;
// slam, dead reckoning corrected by scan matching and a pose graph (systems/slam.hpp); or the
// true pose (the upper bound a perfect localizer would give).
enum class OdometryMode : int32_t { kDeadReckoning = 0, kSlam = 1, kTruePose = 2 };
// Which success definition a run reports as its headline "Success" (and uses for SPL): CoW's
// (STOP near a visible goal instance, RoboTHOR's) or Habitat's (STOP near a goal view point).
enum class SuccessDefinition : int32_t { kCow = 0, kHabitat = 1 };

struct CameraConfig {
  int32_t width = 224;  // pixels
  int32_t height = 224;
  float hfov_deg = 90.0f;  // horizontal field of view

  bool operator==(const CameraConfig&) const = default;
};

// The body the navmesh is built for and the camera it carries.
struct AgentConfig {
  float radius_m = 0.18f;     // LoCoBot-like body: the navmesh's clearance and the map's inflation
  float height_m = 0.88f;     // free height the navmesh needs above the floor
  float max_climb_m = 0.10f;  // highest step the navmesh lets the agent climb
  float camera_height_m = 0.88f;  // above the floor

  bool operator==(const AgentConfig&) const = default;
};

struct ActionConfig {
  float forward_m = 0.25f;  // MOVE_FORWARD
  float turn_deg = 30.0f;   // TURN_LEFT / TURN_RIGHT

  bool operator==(const ActionConfig&) const = default;
};

// Noise drawn into each frame after it is rendered (systems/sensor_noise.hpp), from the slot's
// sensor stream. RGB: habitat-sim's GaussianNoiseModel (value/255 + intensity * N(0, 1), clipped
// to [0, 1], truncated back to 8 bits). Depth: a structured-light model, lateral jitter and axial
// noise as Nguyen et al. (2012) measured for the Kinect, disparity quantized as in the Redwood
// model, readings outside [min, max] and random dropouts returned as 0 (no reading).
struct SensorNoiseConfig {
  bool rgb = false;              // Gaussian noise on colour
  float rgb_intensity = 0.1f;    // std of the noise as a fraction of full scale (255)
  bool depth = false;            // the depth model
  float depth_scale = 1.0f;      // multiplies the lateral and axial std (0: quantization only)
  float depth_min_m = 0.1f;      // nearer readings are dropped
  float depth_max_m = 10.0f;     // farther readings are dropped (the Redwood model's range)
  float depth_dropout = 0.005f;  // probability a pixel returns no reading
  // Keep the rendered frame in the clean_rgb / clean_depth columns beside the noisy one.
  bool keep_clean = false;

  bool operator==(const SensorNoiseConfig&) const = default;
};

// How goals are localized in each frame. The thresholds are CoW's per-benchmark defaults.
struct LocalizerConfig {
  std::string method = "oracle";     // oracle, clip-gradcam, clip-patch or clip-lang
  std::string prompts = "openai";    // CLIP prompt ensemble: openai (80 templates), vg or simple
  std::string weights;               // CLIP safetensors file; empty: the cache's default model
  std::string precision = "f32";     // CLIP GEMMs in f32 or bf16
  float gradcam_threshold = 0.375f;  // Grad-CAM: fire where 10 x relevance exceeds it
  float patch_threshold = 0.91f;     // k-Patch: fire when a patch's softmax exceeds it
  float lang_threshold = 0.25f;      // k-Lang: fire when a position's softmax exceeds it

  bool operator==(const LocalizerConfig&) const = default;
};

// The rewards of the training tasks (systems/reward.hpp), as the reward system computes them.
// explore: CoW's count reward; objectnav: habitat-lab's ObjectNav shaping (its defaults).
struct RewardConfig {
  float explore_new_cell = 0.1f;    // for each cell entered for the first time in the episode
  float explore_step = -0.01f;      // for every action
  float explore_cell_m = 0.125f;    // side of the cells counted
  float objectnav_success = 2.5f;   // when the episode ends in success (the headline definition)
  float objectnav_step = -0.001f;   // for every action (habitat-lab's slack reward)
  float objectnav_progress = 1.0f;  // per metre the geodesic distance to the goal shrank
  bool operator==(const RewardConfig&) const = default;
};

// Start from presetConfig(): a default-constructed Config is habitat-like without categories.
struct Config {
  std::string preset = "habitat-like";
  uint64_t seed = 0;  // run seed; every episode stream derives from (seed, episode id)
  CameraConfig camera;
  AgentConfig agent;
  ActionConfig actions;
  int32_t max_steps = 500;          // steps before an episode ends without STOP
  float success_distance_m = 1.0f;  // CoW success: STOP within this of a goal instance (inclusive)
  float habitat_success_distance_m = 0.1f;  // Habitat success: geodesic to a view point, below this
  SuccessDefinition headline_success = SuccessDefinition::kHabitat;  // what "Success" and SPL mean
  CollisionMode collision = CollisionMode::kSlide;
  ActuationNoise actuation_noise = ActuationNoise::kNone;
  float actuation_noise_scale = 1.0f;  // multiplies the actuation noise's mean and std devs
  OdometryMode odometry = OdometryMode::kDeadReckoning;
  SensorNoiseConfig sensor_noise;
  int32_t threads = 0;        // worker threads; 0: every hardware thread
  int32_t batch_size = 64;    // slots in the agent table
  float map_cell_m = 0.125f;  // top-down map cell, 0.05..0.5 m; the map spans 32 m
  // Points from the floor band up to this height are obstacles on the map; higher ones (wall
  // cabinets, lamps, door lintels) are ones the body passes under, as the navmesh does.
  float map_obstacle_top_m = 1.3f;
  float failure_threshold_m = 0.1f;     // mean and std of |D_t - D_{t-1}| below: action failed
  std::vector<std::string> categories;  // goal categories of the benchmark, in its order
  // Only the episodes whose goal is one of these run (each one of `categories`); empty: all.
  // A held-out split of the goals, as in zero-shot ObjectNav.
  std::vector<std::string> episode_categories;
  LocalizerConfig localizer;
  // The policy: fbe (frontier-based exploration, then CoW's exploit), random (random moves until
  // the localizer fires, then the same exploit: the baseline explorer), learned:FILE (the
  // network cow.learn.export wrote to FILE until the localizer fires, then the same exploit; a
  // navigator network, one that stops, drives the whole episode instead), or python (a policy
  // function cow.evaluate runs in its place).
  std::string explorer = "fbe";
  RewardConfig reward;

  bool operator==(const Config&) const = default;
};

// The named presets, in the order `cow --help` lists them.
const std::vector<std::string>& presetNames();
// Throws cow::Error listing the known presets when `name` is not one of them.
Config presetConfig(std::string_view name);

// Every field, nested as in the structs ({"camera": {"width": 224, ...}, ...}).
nlohmann::json toJson(const Config& config);
// Starts from the preset named by "preset" (habitat-like when absent) and sets every key given,
// so a partial file is a preset plus changes. Unknown keys, wrong types and out-of-range values
// raise cow::Error(source, "<key>: what is wrong").
Config configFromJson(const nlohmann::json& json, std::string_view source = "config");

// A config file's text: configFromJson of the parsed document (a repeated key is refused).
Config configFromText(std::string_view text, const std::string& where);
// Reads / writes a config.json; errors name the file.
Config loadConfig(const std::filesystem::path& path);
void saveConfig(const Config& config, const std::filesystem::path& path);

// Applies one "dotted.key=value" assignment ("camera.width=320", "categories=chair,bed",
// "sensor_noise.rgb=true"). The value is parsed as the key's type; lists are comma-separated.
// The preset is not an override (choose it with --preset). Errors name the assignment.
void applyOverride(Config& config, std::string_view assignment);
// Sets `key` to `value` the same way, errors naming `where` (a flag: "--max-steps").
void setConfigValue(Config& config, std::string_view key, std::string_view value,
                    const std::string& where);

std::string_view toString(CollisionMode mode);
std::string_view toString(ActuationNoise noise);
std::string_view toString(OdometryMode mode);             // "dead-reckoning", "slam", "true-pose"
std::string_view toString(SuccessDefinition definition);  // "cow", "habitat"

}  // namespace cow
