#include "engine/config.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"

namespace cow {
namespace {

using nlohmann::json;

}  // namespace

// Failures print the config as its JSON.
void PrintTo(const Config& c, std::ostream* os) { *os << toJson(c).dump(); }

namespace {

// The message of the cow::Error that `f` throws, "" when it throws nothing.
template <class F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(Config, PresetsDifferWhereTheyShould) {
  const Config habitat = presetConfig("habitat-like");
  const Config robothor = presetConfig("robothor-like");
  const Config challenge = presetConfig("challenge-2021");

  EXPECT_EQ(habitat.categories.size(), 21u);
  EXPECT_EQ(robothor.categories.size(), 12u);
  EXPECT_NE(std::find(habitat.categories.begin(), habitat.categories.end(), "tv_monitor"),
            habitat.categories.end());
  EXPECT_NE(std::find(robothor.categories.begin(), robothor.categories.end(), "AlarmClock"),
            robothor.categories.end());
  EXPECT_EQ(habitat.collision, CollisionMode::kSlide);
  EXPECT_EQ(robothor.collision, CollisionMode::kFail);
  EXPECT_EQ(habitat.actuation_noise, ActuationNoise::kNone);
  EXPECT_EQ(robothor.actuation_noise, ActuationNoise::kRobothor);
  EXPECT_EQ(habitat.headline_success, SuccessDefinition::kHabitat);
  EXPECT_EQ(robothor.headline_success, SuccessDefinition::kCow);

  for (const Config* c : {&habitat, &robothor}) {
    EXPECT_EQ(c->camera.width, 224);
    EXPECT_EQ(c->camera.height, 224);
    EXPECT_FLOAT_EQ(c->camera.hfov_deg, 90.0f);
  }
  EXPECT_EQ(challenge.camera.width, 640);
  EXPECT_EQ(challenge.camera.height, 480);
  EXPECT_FLOAT_EQ(challenge.camera.hfov_deg, 79.0f);
  EXPECT_EQ(challenge.max_steps, 500);
  EXPECT_EQ(challenge.preset, "challenge-2021");

  // What every preset shares: the LoCoBot-like body, the action set, the defaults.
  for (const Config* c : {&habitat, &robothor, &challenge}) {
    EXPECT_FLOAT_EQ(c->agent.radius_m, 0.18f);
    EXPECT_FLOAT_EQ(c->agent.height_m, 0.88f);
    EXPECT_FLOAT_EQ(c->agent.camera_height_m, 0.88f);
    EXPECT_FLOAT_EQ(c->actions.forward_m, 0.25f);
    EXPECT_FLOAT_EQ(c->actions.turn_deg, 30.0f);
    EXPECT_EQ(c->max_steps, 500);
    EXPECT_FLOAT_EQ(c->success_distance_m, 1.0f);
    EXPECT_FLOAT_EQ(c->map_cell_m, 0.125f);
    EXPECT_FLOAT_EQ(c->failure_threshold_m, 0.1f);
    EXPECT_FLOAT_EQ(c->map_obstacle_top_m, 1.3f);
    EXPECT_FLOAT_EQ(c->sensor_noise.rgb_intensity, 0.1f);
    EXPECT_FLOAT_EQ(c->sensor_noise.depth_max_m, 10.0f);
  }
  // Habitat's setting renders noisy RGB-D; RoboTHOR's noise is in the actuation.
  EXPECT_TRUE(habitat.sensor_noise.rgb);
  EXPECT_TRUE(habitat.sensor_noise.depth);
  EXPECT_EQ(habitat.actuation_noise, ActuationNoise::kNone);
  EXPECT_FALSE(robothor.sensor_noise.rgb);
  EXPECT_FALSE(robothor.sensor_noise.depth);
  EXPECT_EQ(robothor.actuation_noise, ActuationNoise::kRobothor);
  EXPECT_NE(habitat, robothor);
  EXPECT_NE(robothor, challenge);
}

TEST(Config, PresetNamesAreListedAndUnknownNamesError) {
  EXPECT_EQ(presetNames(), (std::vector<std::string>{"habitat-like", "robothor-like",
                                                     "challenge-2021", "sh3d-examples"}));
  for (const std::string& n : presetNames()) EXPECT_EQ(presetConfig(n).preset, n);
  const std::string msg = errorOf([] { presetConfig("habitat"); });
  EXPECT_TRUE(contains(msg, "unknown preset 'habitat'")) << msg;
  EXPECT_TRUE(contains(msg, "habitat-like, robothor-like, challenge-2021, sh3d-examples")) << msg;
}

TEST(Config, JsonRoundTripEqualsForEveryPreset) {
  for (const std::string& n : presetNames()) {
    Config c = presetConfig(n);
    c.seed = 0xFFFFFFFFFFFFFFFFull;  // the largest seed survives JSON
    c.threads = 2;
    c.agent.max_climb_m = 0.05f;
    c.habitat_success_distance_m = 0.2f;
    c.headline_success = SuccessDefinition::kCow;
    const json j = toJson(c);
    EXPECT_EQ(configFromJson(j), c) << n;
    // Through text too, as config.json is written.
    EXPECT_EQ(configFromJson(json::parse(j.dump(2))), c) << n;
  }
}

TEST(Config, JsonIsNestedAndReadable) {
  const json j = toJson(presetConfig("robothor-like"));
  EXPECT_EQ(j["preset"], "robothor-like");
  EXPECT_EQ(j["camera"]["width"], 224);
  EXPECT_EQ(j["collision"], "fail");
  EXPECT_EQ(j["actuation_noise"], "robothor");
  EXPECT_EQ(j["sensor_noise"]["rgb"], false);
  EXPECT_EQ(j["odometry"], "dead-reckoning");
  EXPECT_EQ(j["actuation_noise_scale"], 1.0);
  EXPECT_EQ(j["categories"].size(), 12u);
  // Floats print as the decimal a person wrote, not the float's binary expansion.
  const std::string text = j.dump();
  EXPECT_TRUE(contains(text, "\"radius_m\":0.18")) << text;
  EXPECT_FALSE(contains(text, "0.18000")) << text;
  EXPECT_TRUE(contains(text, "\"map_cell_m\":0.125")) << text;
}

TEST(Config, PartialJsonIsAPresetPlusChanges) {
  const Config c = configFromJson(json::parse(R"({"preset": "robothor-like",
      "camera": {"width": 320}, "seed": 9})"));
  Config expect = presetConfig("robothor-like");
  expect.camera.width = 320;
  expect.seed = 9;
  EXPECT_EQ(c, expect);
  EXPECT_EQ(configFromJson(json::object()), presetConfig("habitat-like"));
}

TEST(Config, BadJsonNamesTheKey) {
  auto bad = [](const char* text) {
    return errorOf([&] { configFromJson(json::parse(text), "run/config.json"); });
  };
  std::string m = bad(R"({"camera": {"widht": 3}})");
  EXPECT_TRUE(contains(m, "run/config.json: unknown key 'camera.widht'")) << m;
  EXPECT_TRUE(contains(m, "camera.width")) << m;  // the known keys of the group
  m = bad(R"({"colour": 1})");
  EXPECT_TRUE(contains(m, "unknown key 'colour'")) << m;
  m = bad(R"({"camera": {"width": "wide"}})");
  EXPECT_TRUE(contains(m, "camera.width: expected an integer")) << m;
  m = bad(R"({"camera": {"width": 2.5}})");
  EXPECT_TRUE(contains(m, "camera.width: expected an integer")) << m;
  m = bad(R"({"camera": 3})");
  EXPECT_TRUE(contains(m, "camera: expected an object")) << m;
  m = bad(R"({"camera": {"width": 0}})");
  EXPECT_TRUE(contains(m, "camera.width: must be between 1 and 8192, got 0")) << m;
  m = bad(R"({"camera": {"hfov_deg": 180}})");
  EXPECT_TRUE(contains(m, "camera.hfov_deg: must be")) << m;
  m = bad(R"({"collision": "bounce"})");
  EXPECT_TRUE(contains(m, "collision: unknown value 'bounce' (known: slide, fail)")) << m;
  m = bad(R"({"sensor_noise": {"depth_dropout": 1.5}})");
  EXPECT_TRUE(contains(m, "sensor_noise.depth_dropout: must be >= 0 and <= 1, got 1.5")) << m;
  m = bad(R"({"sensor_noise": {"rgb": 1}})");
  EXPECT_TRUE(contains(m, "sensor_noise.rgb: expected true or false")) << m;
  m = bad(R"({"seed": -4})");
  EXPECT_TRUE(contains(m, "seed: expected a non-negative integer")) << m;
  m = bad(R"({"categories": []})");
  EXPECT_TRUE(contains(m, "categories: must not be empty")) << m;
  m = bad(R"({"categories": ["chair", "chair"]})");
  EXPECT_TRUE(contains(m, "'chair' appears twice")) << m;
  m = bad(R"({"preset": "nope"})");
  EXPECT_TRUE(contains(m, "run/config.json: ")) << m;
  EXPECT_TRUE(contains(m, "unknown preset 'nope'")) << m;
  m = bad(R"([1, 2])");
  EXPECT_TRUE(contains(m, "expected a JSON object")) << m;
  m = bad(R"({"max_steps": 99999999999999999999})");
  EXPECT_TRUE(contains(m, "max_steps:")) << m;
}

TEST(Config, OverridesSetTypedValues) {
  Config c = presetConfig("habitat-like");
  applyOverride(c, "camera.width=320");
  applyOverride(c, "camera.hfov_deg=79.5");
  applyOverride(c, "collision=fail");
  applyOverride(c, "headline_success=cow");
  applyOverride(c, "agent.max_climb_m=0.2");
  applyOverride(c, "seed=18446744073709551615");
  applyOverride(c, "categories=chair, bed,sofa");
  applyOverride(c, "threads=0");
  applyOverride(c, "odometry=slam");
  applyOverride(c, "actuation_noise_scale=2");
  EXPECT_EQ(c.odometry, OdometryMode::kSlam);
  EXPECT_FLOAT_EQ(c.actuation_noise_scale, 2.0f);
  EXPECT_EQ(c.camera.width, 320);
  EXPECT_FLOAT_EQ(c.camera.hfov_deg, 79.5f);
  EXPECT_EQ(c.collision, CollisionMode::kFail);
  EXPECT_EQ(c.headline_success, SuccessDefinition::kCow);
  EXPECT_FLOAT_EQ(c.agent.max_climb_m, 0.2f);
  EXPECT_EQ(c.seed, 0xFFFFFFFFFFFFFFFFull);
  EXPECT_EQ(c.categories, (std::vector<std::string>{"chair", "bed", "sofa"}));
  EXPECT_EQ(c.threads, 0);
  EXPECT_EQ(c.preset, "habitat-like");  // overrides do not change the preset's name
}

TEST(Config, BadOverridesErrorAndLeaveTheConfigAlone) {
  const Config original = presetConfig("habitat-like");
  Config c = original;
  auto bad = [&](const char* text) { return errorOf([&] { applyOverride(c, text); }); };
  std::string m = bad("camera.width");
  EXPECT_TRUE(contains(m, "override 'camera.width': expected key=value")) << m;
  m = bad("camera.width=abc");
  EXPECT_TRUE(contains(m, "expected an integer, got 'abc'")) << m;
  m = bad("camera.width=12px");
  EXPECT_TRUE(contains(m, "expected an integer, got '12px'")) << m;
  m = bad("camera.width=-5");
  EXPECT_TRUE(contains(m, "must be between 1 and 8192")) << m;
  m = bad("camera.depth=3");
  EXPECT_TRUE(contains(m, "unknown key 'camera.depth'")) << m;
  // Bytes that are no text (once the config was accepted, and writing config.json threw).
  m = bad("localizer.weights=w\x1d.safetensors");
  EXPECT_EQ(m,
            "override 'localizer.weights=w\\x1D.safetensors': the value is not UTF-8 text, "
            "or holds a control character");
  m = bad("categories=chair,\xff\xfe");
  EXPECT_TRUE(contains(m, "'categories=chair,\\xFF\\xFE'")) << m;
  EXPECT_TRUE(contains(m, "not UTF-8 text")) << m;
  m = bad("camera.\xc3=1");
  EXPECT_TRUE(contains(m, "unknown key 'camera.\\xC3'")) << m;
  EXPECT_EQ(c, original) << "nothing of a refused override is kept";
  EXPECT_TRUE(contains(m, "camera.hfov_deg")) << m;
  m = bad("sensor_noise.rgb_intensity=-0.1");
  EXPECT_TRUE(contains(m, "override 'sensor_noise.rgb_intensity=-0.1': must be >= 0")) << m;
  m = bad("map_cell_m=0.02");
  EXPECT_TRUE(contains(m, "override 'map_cell_m=0.02': must be >= 0.05 and <= 0.5")) << m;
  m = bad("map_cell_m=1");
  EXPECT_TRUE(contains(m, "must be >= 0.05 and <= 0.5, got 1")) << m;
  m = bad("headline_success=spl");
  EXPECT_TRUE(contains(m, "unknown value 'spl' (known: cow, habitat)")) << m;
  m = bad("sensor_noise.rgb=maybe");
  EXPECT_TRUE(contains(m, "expected true or false")) << m;
  m = bad("actions.forward_m=fast");
  EXPECT_TRUE(contains(m, "expected a number, got 'fast'")) << m;
  m = bad("actuation_noise=loud");
  EXPECT_TRUE(contains(m, "(known: none, robothor)")) << m;
  m = bad("odometry=gps");
  EXPECT_TRUE(contains(m, "(known: dead-reckoning, slam, true-pose)")) << m;
  m = bad("actuation_noise_scale=-1");
  EXPECT_TRUE(contains(m, "actuation_noise_scale")) << m;
  m = bad("categories=chair,,bed");
  EXPECT_TRUE(contains(m, "non-empty")) << m;
  m = bad("preset=robothor-like");
  EXPECT_TRUE(contains(m, "--preset")) << m;
  m = bad("camera=3");
  EXPECT_TRUE(contains(m, "unknown key 'camera'")) << m;
  EXPECT_EQ(c, original);
}

TEST(Config, SaveAndLoadAFile) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("cow_config_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  Config c = presetConfig("challenge-2021");
  c.batch_size = 256;
  saveConfig(c, dir / "config.json");
  EXPECT_EQ(loadConfig(dir / "config.json"), c);

  { std::ofstream(dir / "broken.json") << "{\"camera\": "; }
  std::string m = errorOf([&] { loadConfig(dir / "broken.json"); });
  EXPECT_TRUE(contains(m, "broken.json: malformed JSON")) << m;
  // Two values for one key: the usual readers keep one silently.
  { std::ofstream(dir / "twice.json") << R"({"batch_size": 8, "batch_size": 64})"; }
  m = errorOf([&] { loadConfig(dir / "twice.json"); });
  EXPECT_TRUE(contains(m, "twice.json: ")) << m;
  EXPECT_TRUE(contains(m, "'batch_size' appears twice")) << m;
  m = errorOf([&] { loadConfig(dir / "absent.json"); });
  EXPECT_TRUE(contains(m, "absent.json: cannot open")) << m;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace cow
