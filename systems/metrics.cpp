#include "systems/metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <optional>
#include <unordered_set>

#include <nlohmann/json.hpp>

#include "components/action.hpp"
#include "components/actuation.hpp"
#include "components/episode.hpp"
#include "components/observation.hpp"
#include "components/pose.hpp"
#include "engine/error.hpp"

namespace cow {
namespace {

constexpr std::string_view kFailureNames[] = {"", "step_limit", "stopped_far",
                                              "stopped_not_visible", "unreachable"};

float noNan(float d) { return std::isnan(d) ? kInfiniteDistance : d; }

// The shortest decimal that reads back to `v` (std::to_chars without a format), so lines are
// byte-identical across runs and platforms; non-finite values are JSON null.
void appendFloat(std::string& out, float v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), v);
  COW_ASSERT(ec == std::errc());
  out.append(buf, end);
}

void appendKey(std::string& out, std::string_view key) {
  if (out.size() > 1) out += ',';
  out += '"';
  out += key;
  out += "\":";
}

// The keys of a result line, in the order they are written.
enum Key : int {
  kEpisodeId,
  kScene,
  kCategory,
  kSuccessCow,
  kSuccessHabitat,
  kSpl,
  kSoftSpl,
  kDistanceToGoal,
  kSteps,
  kPathLength,
  kGeodesicStart,
  kActionSuccessRate,
  kStopped,
  kFailureReason,
  kKeyCount
};
constexpr std::string_view kKeyNames[kKeyCount] = {
    "episode_id",      "scene",         "category",       "success_cow",
    "success_habitat", "spl",           "soft_spl",       "distance_to_goal",
    "steps",           "path_length",   "geodesic_start", "action_success_rate",
    "stopped",         "failure_reason"};

// One value of a flat JSON object, kept as parsed; numbers keep their text so that a float is
// read straight from its decimal (never through a double, which could round twice).
struct Value {
  enum Kind { kMissing, kNull, kBool, kInteger, kUnsigned, kFloat, kString };
  Value() = default;
  explicit Value(Kind k) : kind(k) {}
  Kind kind = kMissing;
  bool b = false;
  int64_t i = 0;
  uint64_t u = 0;
  std::string text;  // the string, or a float's token
};

// Collects one flat object's members; anything nested is an error.
class FlatObjectReader : public nlohmann::json_sax<nlohmann::json> {
 public:
  Value values[kKeyCount];
  std::string error;

  bool null() override { return put(Value{Value::kNull}); }
  bool boolean(bool v) override {
    Value x{Value::kBool};
    x.b = v;
    return put(std::move(x));
  }
  bool number_integer(number_integer_t v) override {
    Value x{Value::kInteger};
    x.i = v;
    return put(std::move(x));
  }
  bool number_unsigned(number_unsigned_t v) override {
    Value x{Value::kUnsigned};
    x.u = v;
    return put(std::move(x));
  }
  bool number_float(number_float_t, const string_t& s) override {
    Value x{Value::kFloat};
    x.text = s;
    return put(std::move(x));
  }
  bool string(string_t& s) override {
    Value x{Value::kString};
    x.text = s;
    return put(std::move(x));
  }
  bool binary(binary_t&) override { return fail("binary values are not JSON"); }
  bool start_object(std::size_t) override {
    if (depth_++ > 0) return fail("nested object in '" + std::string(kKeyNames[key_]) + "'");
    return true;
  }
  bool key(string_t& k) override {
    for (int i = 0; i < kKeyCount; ++i)
      if (k == kKeyNames[i]) {
        if (values[i].kind != Value::kMissing) return fail("key '" + k + "' appears twice");
        key_ = i;
        return true;
      }
    return fail("unknown key '" + k + "'");
  }
  bool end_object() override {
    --depth_;
    return true;
  }
  bool start_array(std::size_t) override {
    return fail(depth_ == 0 ? "expected an object, got an array"
                            : "array in '" + std::string(kKeyNames[key_]) + "'");
  }
  bool end_array() override { return true; }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) override {
    // nlohmann's message starts "[json.exception.parse_error.101] parse error at ..."; keep
    // the part after the tag.
    std::string what = e.what();
    const size_t tag = what.find("] ");
    if (error.empty()) error = tag == std::string::npos ? what : what.substr(tag + 2);
    return false;
  }

 private:
  bool put(Value v) {
    if (depth_ == 0) return fail("expected an object");
    values[key_] = std::move(v);
    return true;
  }
  bool fail(std::string what) {
    if (error.empty()) error = std::move(what);
    return false;
  }
  int depth_ = 0;
  int key_ = 0;
};

class LineDecoder {
 public:
  LineDecoder(const Value* values, const std::string& where) : values_(values), where_(where) {}

  const Value& get(Key k) const {
    const Value& v = values_[k];
    if (v.kind == Value::kMissing) bad(k, "missing");
    return v;
  }
  [[noreturn]] void bad(Key k, const std::string& what) const {
    throw Error(where_, std::string(kKeyNames[k]) + ": " + what);
  }
  bool boolean(Key k) const {
    const Value& v = get(k);
    if (v.kind != Value::kBool) bad(k, "expected true or false");
    return v.b;
  }
  std::string string(Key k) const {
    const Value& v = get(k);
    if (v.kind != Value::kString) bad(k, "expected a string");
    return v.text;
  }
  int64_t integer(Key k, int64_t lo, int64_t hi) const {
    const Value& v = get(k);
    int64_t x = 0;
    if (v.kind == Value::kInteger)
      x = v.i;
    else if (v.kind == Value::kUnsigned && v.u <= static_cast<uint64_t>(hi))
      x = static_cast<int64_t>(v.u);
    else if (v.kind == Value::kUnsigned)
      bad(k, "out of range");
    else
      bad(k, "expected an integer");
    if (x < lo || x > hi) bad(k, "out of range");
    return x;
  }
  // A float; null is +inf when `null_is_infinite`, else an error. Non-negative values only.
  float number(Key k, bool null_is_infinite) const {
    const Value& v = get(k);
    float x = 0;
    if (v.kind == Value::kNull && null_is_infinite) return kInfiniteDistance;
    if (v.kind == Value::kInteger) {
      x = static_cast<float>(v.i);
    } else if (v.kind == Value::kUnsigned) {
      x = static_cast<float>(v.u);
    } else if (v.kind == Value::kFloat) {
      const char* b = v.text.data();
      const char* e = b + v.text.size();
      auto [end, ec] = std::from_chars(b, e, x);
      if (ec != std::errc() || end != e) bad(k, "not a float: " + v.text);
    } else {
      bad(k, null_is_infinite ? "expected a number or null" : "expected a number");
    }
    if (!std::isfinite(x) || x < 0) bad(k, "must be finite and non-negative");
    return x;
  }

 private:
  const Value* values_;
  const std::string& where_;
};

}  // namespace

std::string_view toString(FailureReason reason) {
  return kFailureNames[static_cast<int32_t>(reason)];
}

bool cowSuccess(bool stopped, float goal_distance_m, bool goal_visible, float threshold_m) {
  return stopped && goal_visible && goal_distance_m <= threshold_m;  // NaN compares false
}

bool habitatSuccess(bool stopped, float view_point_geodesic_m, float threshold_m) {
  return stopped && view_point_geodesic_m < threshold_m;
}

float pathEfficiency(float geodesic_start_m, float path_length_m) {
  const float l = geodesic_start_m;
  if (!std::isfinite(l) || l < 0) return 0.0f;
  // std::max returns l for a NaN p; the guard keeps 0 / 0 (never moved, started at the goal).
  const float longest = std::max(l, path_length_m);
  return longest > 0 ? l / longest : 1.0f;
}

float spl(bool success, float geodesic_start_m, float path_length_m) {
  return success ? pathEfficiency(geodesic_start_m, path_length_m) : 0.0f;
}

float softSpl(float geodesic_end_m, float geodesic_start_m, float path_length_m) {
  const float d0 = geodesic_start_m, dt = geodesic_end_m;
  if (!std::isfinite(d0) || !std::isfinite(dt) || d0 < 0) return 0.0f;
  const float progress = d0 > 0 ? std::clamp(1.0f - dt / d0, 0.0f, 1.0f) : (dt <= 0 ? 1.0f : 0.0f);
  return progress * pathEfficiency(d0, path_length_m);
}

EpisodeResult evaluateEpisode(const EpisodeMeasurements& m, SuccessDefinition headline,
                              const SuccessThresholds& thresholds) {
  EpisodeResult r;
  r.episode_id = m.episode_id;
  r.scene = m.scene;
  r.category = m.category;
  r.steps = m.steps;
  r.path_length = m.path_length_m;
  r.geodesic_start = noNan(m.geodesic_start_m);
  r.distance_to_goal = noNan(m.geodesic_end_m);
  r.stopped = m.stopped;
  r.action_success_rate =
      m.moves > 0 ? static_cast<float>(m.moves_succeeded) / static_cast<float>(m.moves) : 1.0f;
  if (!std::isfinite(r.geodesic_start)) {
    // habitat-lab never samples such an episode; here it is kept, recorded and left out of
    // every mean (summarize()), so that a broken dataset shows instead of vanishing.
    r.failure_reason = FailureReason::kUnreachable;
    return r;
  }
  const float goal_distance = noNan(m.goal_distance_m);
  r.success_cow = cowSuccess(m.stopped, goal_distance, m.goal_visible, thresholds.cow_distance_m);
  r.success_habitat = habitatSuccess(m.stopped, r.distance_to_goal, thresholds.habitat_distance_m);
  const bool success = headline == SuccessDefinition::kCow ? r.success_cow : r.success_habitat;
  r.spl = spl(success, r.geodesic_start, r.path_length);
  r.soft_spl = softSpl(r.distance_to_goal, r.geodesic_start, r.path_length);
  if (success)
    r.failure_reason = FailureReason::kNone;
  else if (!m.stopped)
    r.failure_reason = FailureReason::kStepLimit;
  else if (headline == SuccessDefinition::kCow && goal_distance <= thresholds.cow_distance_m)
    r.failure_reason = FailureReason::kStoppedNotVisible;
  else
    r.failure_reason = FailureReason::kStoppedFar;
  return r;
}

std::string toJsonLine(const EpisodeResult& r) {
  std::string out = "{";
  appendKey(out, kKeyNames[kEpisodeId]);
  out += std::to_string(r.episode_id);
  // dump() escapes quotes, backslashes and control characters; names are UTF-8.
  appendKey(out, kKeyNames[kScene]);
  out += nlohmann::json(r.scene).dump();
  appendKey(out, kKeyNames[kCategory]);
  out += nlohmann::json(r.category).dump();
  appendKey(out, kKeyNames[kSuccessCow]);
  out += r.success_cow ? "true" : "false";
  appendKey(out, kKeyNames[kSuccessHabitat]);
  out += r.success_habitat ? "true" : "false";
  appendKey(out, kKeyNames[kSpl]);
  appendFloat(out, r.spl);
  appendKey(out, kKeyNames[kSoftSpl]);
  appendFloat(out, r.soft_spl);
  appendKey(out, kKeyNames[kDistanceToGoal]);
  appendFloat(out, r.distance_to_goal);
  appendKey(out, kKeyNames[kSteps]);
  out += std::to_string(r.steps);
  appendKey(out, kKeyNames[kPathLength]);
  appendFloat(out, r.path_length);
  appendKey(out, kKeyNames[kGeodesicStart]);
  appendFloat(out, r.geodesic_start);
  appendKey(out, kKeyNames[kActionSuccessRate]);
  appendFloat(out, r.action_success_rate);
  appendKey(out, kKeyNames[kStopped]);
  out += r.stopped ? "true" : "false";
  appendKey(out, kKeyNames[kFailureReason]);
  out += '"';
  out += toString(r.failure_reason);
  out += '"';
  out += '}';
  return out;
}

EpisodeResult parseJsonLine(std::string_view line, const std::string& where) {
  FlatObjectReader reader;
  const bool ok = nlohmann::json::sax_parse(line, &reader);
  if (!ok) throw Error(where, reader.error.empty() ? "malformed JSON" : reader.error);
  LineDecoder d(reader.values, where);
  EpisodeResult r;
  r.episode_id = d.integer(kEpisodeId, 0, std::numeric_limits<int64_t>::max());
  r.scene = d.string(kScene);
  r.category = d.string(kCategory);
  r.success_cow = d.boolean(kSuccessCow);
  r.success_habitat = d.boolean(kSuccessHabitat);
  r.spl = d.number(kSpl, false);
  r.soft_spl = d.number(kSoftSpl, false);
  r.distance_to_goal = d.number(kDistanceToGoal, true);
  r.steps = static_cast<int32_t>(d.integer(kSteps, 0, std::numeric_limits<int32_t>::max()));
  r.path_length = d.number(kPathLength, false);
  r.geodesic_start = d.number(kGeodesicStart, true);
  r.action_success_rate = d.number(kActionSuccessRate, false);
  r.stopped = d.boolean(kStopped);
  const std::string reason = d.string(kFailureReason);
  const auto* it = std::find(std::begin(kFailureNames), std::end(kFailureNames), reason);
  if (it == std::end(kFailureNames)) d.bad(kFailureReason, "unknown reason '" + reason + "'");
  r.failure_reason = static_cast<FailureReason>(it - std::begin(kFailureNames));
  if (r.spl > 1 || r.soft_spl > 1 || r.action_success_rate > 1)
    throw Error(where, "spl, soft_spl and action_success_rate must be at most 1");
  return r;
}

std::vector<EpisodeResult> readEpisodes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "cannot open for reading");
  std::vector<EpisodeResult> results;
  std::unordered_set<int64_t> seen;
  std::string line;
  int64_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = path.string() + ":" + std::to_string(number);
    EpisodeResult r = parseJsonLine(line, where);
    if (!seen.insert(r.episode_id).second)
      throw Error(where, "episode " + std::to_string(r.episode_id) + " appears twice");
    results.push_back(std::move(r));
  }
  if (in.bad()) throw Error(path.string(), "read failed");
  return results;
}

void writeEpisodes(const std::filesystem::path& path, const std::vector<EpisodeResult>& results) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw Error(path.string(), "cannot open for writing");
  for (const EpisodeResult& r : results) out << toJsonLine(r) << '\n';
  out.flush();
  if (!out) throw Error(path.string(), "write failed");
}

EpisodeLog::EpisodeLog(const std::filesystem::path& path)
    : path_(path), out_(path, std::ios::binary | std::ios::app) {
  if (!out_) throw Error(path.string(), "cannot open for appending");
}

void EpisodeLog::write(const EpisodeResult& result) {
  out_ << toJsonLine(result) << '\n';
  out_.flush();
  if (!out_) throw Error(path_.string(), "write failed");
}

void addMetricsColumns(Table& table) {
  table.add(kMetricPathLength);
  table.add(kMetricPreviousPosition);
  table.add(kMetricSteps);
  table.add(kMetricMoves);
  table.add(kMetricMovesSucceeded);
  std::span<float> start = table.add(kMetricStartGeodesic);
  std::fill(start.begin(), start.end(), kInfiniteDistance);
  table.add(kMetricEpisodeEnd);
}

void resetEpisodeMetrics(Table& table, int32_t slot, float geodesic_start_m) {
  const auto s = static_cast<size_t>(slot);
  COW_ASSERT(slot >= 0 && slot < table.capacity());
  table.get(kMetricPathLength)[s] = 0.0f;
  table.get(kMetricPreviousPosition)[s] = table.get(kTruePose)[s].position;
  table.get(kMetricSteps)[s] = 0;
  table.get(kMetricMoves)[s] = 0;
  table.get(kMetricMovesSucceeded)[s] = 0;
  table.get(kMetricStartGeodesic)[s] = geodesic_start_m;
  table.get(kMetricEpisodeEnd)[s] = static_cast<int32_t>(EpisodeEnd::kRunning);
}

int64_t metricsSystem(int32_t max_steps, Table& table) {
  const std::span<const int32_t> active = table.has(kActive.name)
                                              ? std::span<const int32_t>(table.get(kActive))
                                              : std::span<const int32_t>();
  const std::span<const int32_t> action = std::as_const(table).get(kAction);
  const std::span<const int32_t> action_success = std::as_const(table).get(kActionSuccess);
  const std::span<const Pose> pose = std::as_const(table).get(kTruePose);
  const std::span<float> path = table.get(kMetricPathLength);
  const std::span<Vec3f> previous = table.get(kMetricPreviousPosition);
  const std::span<int32_t> steps = table.get(kMetricSteps);
  const std::span<int32_t> moves = table.get(kMetricMoves);
  const std::span<int32_t> moves_succeeded = table.get(kMetricMovesSucceeded);
  const std::span<int32_t> end = table.get(kMetricEpisodeEnd);
  // A few additions per slot: a serial loop beats the cost of spreading it over threads.
  int64_t processed = 0;
  for (size_t s = 0; s < static_cast<size_t>(table.capacity()); ++s) {
    if (!active.empty() && active[s] == 0) continue;
    if (end[s] != static_cast<int32_t>(EpisodeEnd::kRunning)) continue;  // awaiting its refill
    if (action[s] == kNoAction) continue;  // a new episode: no action executed yet
    ++processed;
    ++steps[s];
    const bool stop = action[s] == static_cast<int32_t>(Action::kStop);
    if (!stop) {
      ++moves[s];
      moves_succeeded[s] += action_success[s] != 0 ? 1 : 0;
    }
    path[s] += length(pose[s].position - previous[s]);
    previous[s] = pose[s].position;
    if (stop)
      end[s] = static_cast<int32_t>(EpisodeEnd::kStopped);
    else if (steps[s] >= max_steps)
      end[s] = static_cast<int32_t>(EpisodeEnd::kStepLimit);
  }
  return processed;
}

namespace {

// Horizontal distance from (x, z) to a box's footprint; 0 inside it.
float footprintDistance(const Aabb& box, float x, float z) {
  const float dx = std::max({box.lo.x - x, 0.0f, x - box.hi.x});
  const float dz = std::max({box.lo.z - z, 0.0f, z - box.hi.z});
  return std::sqrt(dx * dx + dz * dz);
}

}  // namespace

void measureEpisodeEnd(const Table& table, int32_t slot, const Scene& scene, const NavMesh& navmesh,
                       std::span<const ObjectGoal> goals, EpisodeMeasurements& m) {
  const Vec3f position = table.get(kTruePose)[static_cast<size_t>(slot)].position;
  std::vector<Vec3f> view_points;
  m.goal_distance_m = kInfiniteDistance;
  for (const ObjectGoal& goal : goals) {
    view_points.insert(view_points.end(), goal.view_points.begin(), goal.view_points.end());
    if (goal.object_id >= 1 && goal.object_id <= static_cast<int32_t>(scene.instances.size())) {
      const Aabb& box = scene.instances[static_cast<size_t>(goal.object_id - 1)].bounds;
      m.goal_distance_m =
          std::min(m.goal_distance_m, footprintDistance(box, position.x, position.z));
    }
  }
  NavQuery query(navmesh);
  m.geodesic_end_m =
      view_points.empty() ? kInfiniteDistance : query.geodesicDistanceToAny(position, view_points);
  const std::span<const int32_t> seen = table.slot(kInstance, slot);
  m.goal_visible = false;
  for (const ObjectGoal& goal : goals) {
    if (std::find(seen.begin(), seen.end(), goal.object_id) != seen.end()) {
      m.goal_visible = true;
      break;
    }
  }
}

EpisodeMeasurements measurementsFromSlot(const Table& table, int32_t slot) {
  COW_ASSERT(slot >= 0 && slot < table.capacity());
  const auto s = static_cast<size_t>(slot);
  EpisodeMeasurements m;
  m.stopped = table.get(kMetricEpisodeEnd)[s] == static_cast<int32_t>(EpisodeEnd::kStopped);
  m.steps = table.get(kMetricSteps)[s];
  m.moves = table.get(kMetricMoves)[s];
  m.moves_succeeded = table.get(kMetricMovesSucceeded)[s];
  m.path_length_m = table.get(kMetricPathLength)[s];
  m.geodesic_start_m = table.get(kMetricStartGeodesic)[s];
  return m;
}

}  // namespace cow
