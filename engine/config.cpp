#include "engine/config.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <span>
#include <sstream>
#include <variant>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"
#include "json/json.hpp"

namespace cow {
namespace {

using nlohmann::json;

// The 21 ObjectNav categories of Habitat's MP3D split, in mpcat40 order.
const std::vector<std::string> kHabitatCategories = {
    "chair",   "table",      "picture",       "cabinet",
    "cushion", "sofa",       "bed",           "chest_of_drawers",
    "plant",   "sink",       "toilet",        "stool",
    "towel",   "tv_monitor", "shower",        "bathtub",
    "counter", "fireplace",  "gym_equipment", "seating",
    "clothes"};
// The 12 RoboTHOR ObjectNav categories, in the challenge's (alphabetical) order.
const std::vector<std::string> kRobothorCategories = {
    "AlarmClock", "Apple",  "BaseballBat", "BasketBall",  "Bowl",       "GarbageCan",
    "HousePlant", "Laptop", "Mug",         "SprayBottle", "Television", "Vase"};

const std::vector<std::string> kPresetNames = {"habitat-like", "robothor-like", "challenge-2021",
                                               "sh3d-examples"};

constexpr std::string_view kCollisionNames[] = {"slide", "fail"};
constexpr std::string_view kActuationNames[] = {"none", "robothor"};
constexpr std::string_view kOdometryNames[] = {"dead-reckoning", "slam", "true-pose"};
constexpr std::string_view kSuccessNames[] = {"cow", "habitat"};
constexpr std::string_view kLocalizerMethods[] = {"oracle", "clip-gradcam", "clip-patch",
                                                  "clip-lang"};
constexpr std::string_view kPromptSets[] = {"openai", "vg", "simple"};
constexpr std::string_view kPrecisions[] = {"f32", "bf16"};
constexpr std::string_view kExplorers[] = {"fbe", "random", "python"};
// learned:FILE, the network file cow.learn.export writes.
constexpr std::string_view kExplorerPrefixes[] = {"learned:"};

// One field of Config, reached through a reference accessor so that one table drives
// toJson, configFromJson and applyOverride alike.
struct IntField {
  int32_t& (*ref)(Config&);
  int64_t lo, hi;
};
struct SeedField {
  uint64_t& (*ref)(Config&);
};
struct FloatField {
  float& (*ref)(Config&);
  double lo, hi;
  bool lo_open;  // lo itself is not allowed
};
struct BoolField {
  bool& (*ref)(Config&);
};
struct StringField {
  std::string& (*ref)(Config&);
  std::span<const std::string_view> allowed;  // empty (and no prefixes): anything
  // Also allowed: one of these followed by a non-empty FILE (listed as "<prefix>FILE").
  std::span<const std::string_view> prefixes = {};
};
struct EnumField {
  int32_t (*get)(const Config&);
  void (*set)(Config&, int32_t);
  std::span<const std::string_view> names;  // index = enum value
};
struct ListField {
  std::vector<std::string>& (*ref)(Config&);
  bool may_be_empty = false;  // an empty list means "no restriction" (written as an empty value)
};

struct Field {
  std::string_view key;  // dotted path in the JSON
  std::variant<IntField, SeedField, FloatField, BoolField, StringField, EnumField, ListField> kind;
};

const std::vector<Field>& fields() {
  static const std::vector<Field> kFields = {
      {"preset", StringField{[](Config& c) -> std::string& { return c.preset; }, {}}},
      {"seed", SeedField{[](Config& c) -> uint64_t& { return c.seed; }}},
      {"camera.width", IntField{[](Config& c) -> int32_t& { return c.camera.width; }, 1, 8192}},
      {"camera.height", IntField{[](Config& c) -> int32_t& { return c.camera.height; }, 1, 8192}},
      {"camera.hfov_deg",
       FloatField{[](Config& c) -> float& { return c.camera.hfov_deg; }, 0, 179.9, true}},
      {"agent.radius_m",
       FloatField{[](Config& c) -> float& { return c.agent.radius_m; }, 0, 2, true}},
      {"agent.height_m",
       FloatField{[](Config& c) -> float& { return c.agent.height_m; }, 0, 5, true}},
      {"agent.max_climb_m",
       FloatField{[](Config& c) -> float& { return c.agent.max_climb_m; }, 0, 1, false}},
      {"agent.camera_height_m",
       FloatField{[](Config& c) -> float& { return c.agent.camera_height_m; }, 0, 5, true}},
      {"actions.forward_m",
       FloatField{[](Config& c) -> float& { return c.actions.forward_m; }, 0, 5, true}},
      {"actions.turn_deg",
       FloatField{[](Config& c) -> float& { return c.actions.turn_deg; }, 0, 180, true}},
      {"max_steps", IntField{[](Config& c) -> int32_t& { return c.max_steps; }, 1, 10'000'000}},
      {"success_distance_m",
       FloatField{[](Config& c) -> float& { return c.success_distance_m; }, 0, 100, true}},
      {"habitat_success_distance_m",
       FloatField{[](Config& c) -> float& { return c.habitat_success_distance_m; }, 0, 100, true}},
      {"headline_success",
       EnumField{
           [](const Config& c) { return static_cast<int32_t>(c.headline_success); },
           [](Config& c, int32_t v) { c.headline_success = static_cast<SuccessDefinition>(v); },
           kSuccessNames}},
      {"collision",
       EnumField{[](const Config& c) { return static_cast<int32_t>(c.collision); },
                 [](Config& c, int32_t v) { c.collision = static_cast<CollisionMode>(v); },
                 kCollisionNames}},
      {"actuation_noise",
       EnumField{[](const Config& c) { return static_cast<int32_t>(c.actuation_noise); },
                 [](Config& c, int32_t v) { c.actuation_noise = static_cast<ActuationNoise>(v); },
                 kActuationNames}},
      {"actuation_noise_scale",
       FloatField{[](Config& c) -> float& { return c.actuation_noise_scale; }, 0, 100, false}},
      {"odometry",
       EnumField{[](const Config& c) { return static_cast<int32_t>(c.odometry); },
                 [](Config& c, int32_t v) { c.odometry = static_cast<OdometryMode>(v); },
                 kOdometryNames}},
      {"sensor_noise.rgb", BoolField{[](Config& c) -> bool& { return c.sensor_noise.rgb; }}},
      {"sensor_noise.rgb_intensity",
       FloatField{[](Config& c) -> float& { return c.sensor_noise.rgb_intensity; }, 0, 1, false}},
      {"sensor_noise.depth", BoolField{[](Config& c) -> bool& { return c.sensor_noise.depth; }}},
      {"sensor_noise.depth_scale",
       FloatField{[](Config& c) -> float& { return c.sensor_noise.depth_scale; }, 0, 10, false}},
      {"sensor_noise.depth_min_m",
       FloatField{[](Config& c) -> float& { return c.sensor_noise.depth_min_m; }, 0, 100, false}},
      {"sensor_noise.depth_max_m",
       FloatField{[](Config& c) -> float& { return c.sensor_noise.depth_max_m; }, 0, 1000, true}},
      {"sensor_noise.depth_dropout",
       FloatField{[](Config& c) -> float& { return c.sensor_noise.depth_dropout; }, 0, 1, false}},
      {"sensor_noise.keep_clean",
       BoolField{[](Config& c) -> bool& { return c.sensor_noise.keep_clean; }}},
      {"threads", IntField{[](Config& c) -> int32_t& { return c.threads; }, 0, 4096}},
      {"batch_size", IntField{[](Config& c) -> int32_t& { return c.batch_size; }, 1, 1 << 20}},
      {"map_cell_m",
       FloatField{[](Config& c) -> float& { return c.map_cell_m; }, 0.05, 0.5, false}},
      {"map_obstacle_top_m",
       FloatField{[](Config& c) -> float& { return c.map_obstacle_top_m; }, 0.2, 10, false}},
      {"failure_threshold_m",
       FloatField{[](Config& c) -> float& { return c.failure_threshold_m; }, 0, 10, false}},
      {"categories",
       ListField{[](Config& c) -> std::vector<std::string>& { return c.categories; }}},
      {"episode_categories",
       ListField{[](Config& c) -> std::vector<std::string>& { return c.episode_categories; },
                 true}},
      {"explorer", StringField{[](Config& c) -> std::string& { return c.explorer; }, kExplorers,
                               kExplorerPrefixes}},
      {"localizer.method", StringField{[](Config& c) -> std::string& { return c.localizer.method; },
                                       kLocalizerMethods}},
      {"localizer.prompts",
       StringField{[](Config& c) -> std::string& { return c.localizer.prompts; }, kPromptSets}},
      {"localizer.weights",
       StringField{[](Config& c) -> std::string& { return c.localizer.weights; }, {}}},
      {"localizer.precision",
       StringField{[](Config& c) -> std::string& { return c.localizer.precision; }, kPrecisions}},
      {"localizer.gradcam_threshold",
       FloatField{[](Config& c) -> float& { return c.localizer.gradcam_threshold; }, 0, 1e3,
                  false}},
      {"localizer.patch_threshold",
       FloatField{[](Config& c) -> float& { return c.localizer.patch_threshold; }, 0, 1, false}},
      {"localizer.lang_threshold",
       FloatField{[](Config& c) -> float& { return c.localizer.lang_threshold; }, 0, 1, false}},
      {"reward.explore_new_cell",
       FloatField{[](Config& c) -> float& { return c.reward.explore_new_cell; }, -1e6, 1e6, false}},
      {"reward.explore_step",
       FloatField{[](Config& c) -> float& { return c.reward.explore_step; }, -1e6, 1e6, false}},
      {"reward.explore_cell_m",
       FloatField{[](Config& c) -> float& { return c.reward.explore_cell_m; }, 0.05, 0.5, false}},
      {"reward.objectnav_success",
       FloatField{[](Config& c) -> float& { return c.reward.objectnav_success; }, -1e6, 1e6,
                  false}},
      {"reward.objectnav_step",
       FloatField{[](Config& c) -> float& { return c.reward.objectnav_step; }, -1e6, 1e6, false}},
      {"reward.objectnav_progress",
       FloatField{[](Config& c) -> float& { return c.reward.objectnav_progress; }, -1e6, 1e6,
                  false}},
  };
  return kFields;
}

const Field* findField(std::string_view key) {
  for (const Field& f : fields())
    if (f.key == key) return &f;
  return nullptr;
}

// True when `prefix` names a group of fields ("camera" for camera.width...).
bool isGroup(std::string_view prefix) {
  for (const Field& f : fields())
    if (f.key.size() > prefix.size() && f.key.starts_with(prefix) && f.key[prefix.size()] == '.')
      return true;
  return false;
}

std::string join(std::span<const std::string_view> names) {
  std::string s;
  for (std::string_view n : names) {
    if (!s.empty()) s += ", ";
    s += n;
  }
  return s;
}

// The known keys next to an unknown one: those of its group, else every key.
std::string knownKeys(std::string_view key) {
  const size_t dot = key.rfind('.');
  const std::string_view group = dot == std::string_view::npos ? "" : key.substr(0, dot);
  std::vector<std::string_view> keys;
  for (const Field& f : fields())
    if (group.empty() ||
        (f.key.starts_with(group) && f.key.size() > group.size() && f.key[group.size()] == '.'))
      keys.push_back(f.key);
  if (keys.empty())
    for (const Field& f : fields()) keys.push_back(f.key);
  return join(keys);
}

// Thrown by setField with the problem only; callers add which file or override it came from.
struct FieldError {
  std::string what;
};

std::string describe(const json& v) {
  std::string s = v.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

json getField(const Field& f, const Config& config) {
  Config& c = const_cast<Config&>(config);  // the accessors only read here
  return std::visit(
      [&](const auto& k) -> json {
        using K = std::decay_t<decltype(k)>;
        if constexpr (std::is_same_v<K, FloatField>)
          return shortestDouble(k.ref(c));  // config.json says 0.18, not 0.18000000715255737
        else if constexpr (std::is_same_v<K, EnumField>)
          return std::string(k.names[k.get(c)]);
        else
          return k.ref(c);
      },
      f.kind);
}

void setField(const Field& f, Config& c, const json& v) {
  std::visit(
      [&](const auto& k) {
        using K = std::decay_t<decltype(k)>;
        if constexpr (std::is_same_v<K, IntField>) {
          if (!v.is_number_integer()) throw FieldError{"expected an integer, got " + describe(v)};
          const std::string range =
              "must be between " + std::to_string(k.lo) + " and " + std::to_string(k.hi);
          // An unsigned JSON number above int64's range is out of every field's range.
          if (v.is_number_unsigned() && v.get<uint64_t>() > static_cast<uint64_t>(k.hi))
            throw FieldError{range + ", got " + describe(v)};
          const int64_t x = v.get<int64_t>();
          if (x < k.lo || x > k.hi) throw FieldError{range + ", got " + std::to_string(x)};
          k.ref(c) = static_cast<int32_t>(x);
        } else if constexpr (std::is_same_v<K, SeedField>) {
          if (!v.is_number_integer() || (!v.is_number_unsigned() && v.get<int64_t>() < 0))
            throw FieldError{"expected a non-negative integer, got " + describe(v)};
          k.ref(c) = v.get<uint64_t>();
        } else if constexpr (std::is_same_v<K, FloatField>) {
          if (!v.is_number()) throw FieldError{"expected a number, got " + describe(v)};
          const double x = v.get<double>();
          const bool low = k.lo_open ? !(x > k.lo) : !(x >= k.lo);
          if (!std::isfinite(x) || low || x > k.hi) {
            std::ostringstream msg;
            msg << "must be " << (k.lo_open ? "> " : ">= ") << k.lo << " and <= " << k.hi
                << ", got " << describe(v);
            throw FieldError{msg.str()};
          }
          k.ref(c) = static_cast<float>(x);
        } else if constexpr (std::is_same_v<K, BoolField>) {
          if (!v.is_boolean()) throw FieldError{"expected true or false, got " + describe(v)};
          k.ref(c) = v.get<bool>();
        } else if constexpr (std::is_same_v<K, StringField>) {
          if (!v.is_string()) throw FieldError{"expected a string, got " + describe(v)};
          const std::string s = v.get<std::string>();
          bool ok = k.allowed.empty() && k.prefixes.empty();
          for (std::string_view a : k.allowed) ok = ok || a == s;
          std::string known = join(k.allowed);
          for (std::string_view p : k.prefixes) {
            ok = ok || (s.size() > p.size() && s.starts_with(p));
            known += (known.empty() ? "" : ", ") + std::string(p) + "FILE";
          }
          if (!ok) throw FieldError{"unknown value '" + s + "' (known: " + known + ")"};
          k.ref(c) = s;
        } else if constexpr (std::is_same_v<K, EnumField>) {
          if (!v.is_string()) throw FieldError{"expected a string, got " + describe(v)};
          const std::string s = v.get<std::string>();
          for (size_t i = 0; i < k.names.size(); ++i)
            if (k.names[i] == s) return k.set(c, static_cast<int32_t>(i));
          throw FieldError{"unknown value '" + s + "' (known: " + join(k.names) + ")"};
        } else if constexpr (std::is_same_v<K, ListField>) {
          if (!v.is_array()) throw FieldError{"expected a list of strings, got " + describe(v)};
          std::vector<std::string> list;
          for (const json& e : v) {
            if (!e.is_string() || e.get<std::string>().empty())
              throw FieldError{"expected a list of non-empty strings, got " + describe(e)};
            for (const std::string& seen : list)
              if (seen == e.get<std::string>()) throw FieldError{"'" + seen + "' appears twice"};
            list.push_back(e.get<std::string>());
          }
          if (list.empty() && !k.may_be_empty) throw FieldError{"must not be empty"};
          k.ref(c) = std::move(list);
        }
      },
      f.kind);
}

// Overlays every key of `object` (at dotted `prefix`) onto `c`.
void overlay(Config& c, const json& object, const std::string& prefix, std::string_view source) {
  for (auto it = object.begin(); it != object.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (key == "preset") continue;  // chose the base already
    if (const Field* f = findField(key)) {
      try {
        setField(*f, c, it.value());
      } catch (const FieldError& e) {
        throw Error(std::string(source), key + ": " + e.what);
      }
    } else if (isGroup(key)) {
      if (!it.value().is_object())
        throw Error(std::string(source), key + ": expected an object, got " + describe(it.value()));
      overlay(c, it.value(), key, source);
    } else {
      throw Error(std::string(source), "unknown key '" + key + "' (known: " + knownKeys(key) + ")");
    }
  }
}

// Text of an override -> the JSON value setField expects for that field.
json parseValue(const Field& f, std::string_view text) {
  return std::visit(
      [&](const auto& k) -> json {
        using K = std::decay_t<decltype(k)>;
        if constexpr (std::is_same_v<K, IntField> || std::is_same_v<K, SeedField>) {
          if constexpr (std::is_same_v<K, SeedField>) {
            uint64_t x = 0;
            auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
            if (ec == std::errc() && p == text.data() + text.size()) return x;
          } else {
            int64_t x = 0;
            auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
            if (ec == std::errc() && p == text.data() + text.size()) return x;
          }
          throw FieldError{"expected an integer, got '" + std::string(text) + "'"};
        } else if constexpr (std::is_same_v<K, FloatField>) {
          double x = 0;
          auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), x);
          if (ec != std::errc() || p != text.data() + text.size())
            throw FieldError{"expected a number, got '" + std::string(text) + "'"};
          return x;
        } else if constexpr (std::is_same_v<K, BoolField>) {
          if (text == "true" || text == "1" || text == "on") return true;
          if (text == "false" || text == "0" || text == "off") return false;
          throw FieldError{"expected true or false, got '" + std::string(text) + "'"};
        } else if constexpr (std::is_same_v<K, ListField>) {
          json list = json::array();
          if (text.empty() && k.may_be_empty) return list;
          size_t start = 0;
          while (start <= text.size()) {
            size_t end = text.find(',', start);
            if (end == std::string_view::npos) end = text.size();
            std::string_view item = text.substr(start, end - start);
            while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
            while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
            list.push_back(std::string(item));
            start = end + 1;
          }
          return list;
        } else {
          return std::string(text);
        }
      },
      f.kind);
}

}  // namespace

const std::vector<std::string>& presetNames() { return kPresetNames; }

Config presetConfig(std::string_view name) {
  Config c;
  c.preset = std::string(name);
  // sh3d-examples: Sweet Home 3D's example homes under Habitat's rules.
  if (name == "habitat-like" || name == "sh3d-examples") {
    c.categories = kHabitatCategories;
    c.collision = CollisionMode::kSlide;
    c.actuation_noise = ActuationNoise::kNone;
    c.headline_success = SuccessDefinition::kHabitat;
    c.sensor_noise.rgb = true;  // as Habitat's challenges render RGB-D
    c.sensor_noise.depth = true;
  } else if (name == "robothor-like" || name == "challenge-2021") {
    c.categories = kRobothorCategories;
    c.collision = CollisionMode::kFail;
    c.actuation_noise = ActuationNoise::kRobothor;
    c.headline_success = SuccessDefinition::kCow;  // CoW's and RoboTHOR's definition
    // CoW's RoboTHOR thresholds (its Habitat ones are the LocalizerConfig defaults).
    c.localizer.gradcam_threshold = 0.625f;
    c.localizer.patch_threshold = 0.875f;
    if (name == "challenge-2021") {
      // The RoboTHOR ObjectNav challenge 2021 camera.
      c.camera = {640, 480, 79.0f};
      c.max_steps = 500;
    }
  } else {
    std::string known;
    for (const std::string& n : kPresetNames) known += (known.empty() ? "" : ", ") + n;
    throw Error("preset", "unknown preset '" + std::string(name) + "' (known: " + known + ")");
  }
  return c;
}

nlohmann::json toJson(const Config& config) {
  json j = json::object();
  for (const Field& f : fields()) {
    json* node = &j;
    std::string_view key = f.key;
    for (size_t dot; (dot = key.find('.')) != std::string_view::npos; key.remove_prefix(dot + 1))
      node = &(*node)[std::string(key.substr(0, dot))];
    (*node)[std::string(key)] = getField(f, config);
  }
  return j;
}

Config configFromJson(const nlohmann::json& json, std::string_view source) {
  if (!json.is_object())
    throw Error(std::string(source), "expected a JSON object, got " + describe(json));
  std::string preset = "habitat-like";
  if (auto it = json.find("preset"); it != json.end()) {
    if (!it->is_string())
      throw Error(std::string(source), "preset: expected a string, got " + describe(*it));
    preset = it->get<std::string>();
  }
  Config c;
  try {
    c = presetConfig(preset);
  } catch (const Error& e) {
    throw Error(std::string(source), e.what());
  }
  overlay(c, json, "", source);
  return c;
}

Config configFromText(std::string_view text, const std::string& where) {
  return configFromJson(nlohmann::json(parseJson(text, where)), where);
}

Config loadConfig(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec))
    throw Error(path.string(), "cannot open the config file");
  return configFromText(readFileBytes(path), path.string());
}

void saveConfig(const Config& config, const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out) throw Error(path.string(), "cannot write the config file");
  out << toJson(config).dump(2) << "\n";
  if (!out) throw Error(path.string(), "write failed");
}

void applyOverride(Config& config, std::string_view assignment) {
  const std::string where = "override '" + printableText(assignment) + "'";
  const size_t eq = assignment.find('=');
  if (eq == std::string_view::npos || eq == 0) throw Error(where, "expected key=value");
  setConfigValue(config, assignment.substr(0, eq), assignment.substr(eq + 1), where);
}

void setConfigValue(Config& config, std::string_view key, std::string_view text,
                    const std::string& where) {
  if (key == "preset") throw Error(where, "the preset is chosen with --preset, not overridden");
  if (!isPlainText(text))
    throw Error(where, "the value is not UTF-8 text, or holds a control character");
  const Field* f = findField(key);
  if (f == nullptr)
    throw Error(where, "unknown key '" + printableText(key) + "' (known: " + knownKeys(key) + ")");
  Config updated = config;  // all or nothing
  try {
    setField(*f, updated, parseValue(*f, text));
  } catch (const FieldError& e) {
    throw Error(where, e.what);
  }
  config = std::move(updated);
}

std::string_view toString(CollisionMode mode) { return kCollisionNames[static_cast<int>(mode)]; }
std::string_view toString(OdometryMode mode) { return kOdometryNames[static_cast<int>(mode)]; }
std::string_view toString(ActuationNoise noise) { return kActuationNames[static_cast<int>(noise)]; }
std::string_view toString(SuccessDefinition definition) {
  return kSuccessNames[static_cast<int>(definition)];
}

}  // namespace cow
