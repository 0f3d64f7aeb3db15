#include "io/episodes.hpp"

#include <charconv>
#include <cmath>
#include <unordered_set>

#include "engine/error.hpp"
#include "json/json.hpp"

namespace cow {
namespace {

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

// The keys of a result line, in the order toJsonLine writes them.
constexpr std::string_view kKeys[] = {"episode_id",
                                      "index",
                                      "scene",
                                      "category",
                                      "success_cow",
                                      "success_habitat",
                                      "spl",
                                      "soft_spl",
                                      "distance_to_goal",
                                      "steps",
                                      "path_length",
                                      "geodesic_start",
                                      "action_success_rate",
                                      "ate",
                                      "stopped",
                                      "failure_reason",
                                      "retargets",
                                      "goal_frontiers",
                                      "map_resets"};

// A float of a result: finite and non-negative, or null for +inf where `null_is_infinite`.
float nonNegative(const JsonFields& f, const std::string& key, bool null_is_infinite) {
  if (f.isNull(key) && null_is_infinite) return kInfiniteDistance;
  if (!f.at(key).is_number())
    f.fail(key, null_is_infinite ? "expected a number or null" : "expected a number");
  const double d = f.at(key).get<double>();
  const float x = static_cast<float>(d);
  if (!std::isfinite(x) || x < 0) f.fail(key, "must be finite and non-negative");
  return x;
}

}  // namespace

std::string toJsonLine(const EpisodeResult& r) {
  std::string out = "{";
  // dump() escapes quotes, backslashes and control characters; names are UTF-8.
  appendKey(out, "episode_id");
  out += Json(r.episode_id).dump();
  appendKey(out, "index");
  out += std::to_string(r.index);
  appendKey(out, "scene");
  out += Json(r.scene).dump();
  appendKey(out, "category");
  out += Json(r.category).dump();
  appendKey(out, "success_cow");
  out += r.success_cow ? "true" : "false";
  appendKey(out, "success_habitat");
  out += r.success_habitat ? "true" : "false";
  appendKey(out, "spl");
  appendFloat(out, r.spl);
  appendKey(out, "soft_spl");
  appendFloat(out, r.soft_spl);
  appendKey(out, "distance_to_goal");
  appendFloat(out, r.distance_to_goal);
  appendKey(out, "steps");
  out += std::to_string(r.steps);
  appendKey(out, "path_length");
  appendFloat(out, r.path_length);
  appendKey(out, "geodesic_start");
  appendFloat(out, r.geodesic_start);
  appendKey(out, "action_success_rate");
  appendFloat(out, r.action_success_rate);
  appendKey(out, "ate");
  appendFloat(out, r.ate);
  appendKey(out, "stopped");
  out += r.stopped ? "true" : "false";
  appendKey(out, "failure_reason");
  out += '"';
  out += toString(r.failure_reason);
  out += '"';
  for (int32_t k = 0; k < kPolicyFallbackCount; ++k) {
    appendKey(out, toString(static_cast<PolicyFallback>(k)));
    out += std::to_string(r.fallbacks[static_cast<size_t>(k)]);
  }
  out += '}';
  return out;
}

EpisodeResult parseJsonLine(std::string_view line, const std::string& where) {
  // Floats are read as written: straight from their decimals to the nearest float.
  const Json j = parseJson(line, where, JsonFloats::kFloat32);
  const JsonFields f(j, "", where);
  f.onlyKeys(kKeys);
  for (const auto& [key, value] : j.items())
    if (value.is_structured())
      f.fail(key, std::string("nested ") + value.type_name() + " (a line is one flat object)");
  EpisodeResult r;
  r.episode_id = f.str("episode_id");
  r.index = f.integer("index", 0, std::numeric_limits<int64_t>::max());
  r.scene = f.str("scene");
  r.category = f.str("category");
  r.success_cow = f.boolean("success_cow");
  r.success_habitat = f.boolean("success_habitat");
  r.spl = nonNegative(f, "spl", false);
  r.soft_spl = nonNegative(f, "soft_spl", false);
  r.distance_to_goal = nonNegative(f, "distance_to_goal", true);
  r.steps = static_cast<int32_t>(f.integer("steps", 0, std::numeric_limits<int32_t>::max()));
  r.path_length = nonNegative(f, "path_length", false);
  r.geodesic_start = nonNegative(f, "geodesic_start", true);
  r.action_success_rate = nonNegative(f, "action_success_rate", false);
  r.ate = nonNegative(f, "ate", false);
  r.stopped = f.boolean("stopped");
  const std::string reason = f.str("failure_reason");
  const std::optional<FailureReason> known = failureReasonFromString(reason);
  if (!known) f.fail("failure_reason", "unknown reason '" + reason + "'");
  r.failure_reason = *known;
  for (int32_t k = 0; k < kPolicyFallbackCount; ++k)
    r.fallbacks[static_cast<size_t>(k)] =
        static_cast<int32_t>(f.integer(std::string(toString(static_cast<PolicyFallback>(k))), 0,
                                       std::numeric_limits<int32_t>::max()));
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
    if (!seen.insert(r.index).second)
      throw Error(where, "episode " + r.episode_id + " (index " + std::to_string(r.index) +
                             ") appears twice");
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

}  // namespace cow
