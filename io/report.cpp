#include "io/report.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "engine/error.hpp"
#include "io/episodes.hpp"
#include "io/html.hpp"
#include "io/summary.hpp"
#include "io/trajectory.hpp"
#include "io/video.hpp"
#include "json/json.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;
using html::escape;
using html::niceStep;
using html::num;
using html::px;
using html::svgLine;
using html::svgOpen;
using html::svgText;

// ---- Formatting, exactly as summary.md does it ------------------------------------------------

std::string fixed(double v, int decimals) { return formatFixed(v, decimals); }
std::string percent(double fraction) { return formatPercent(fraction); }

std::string base64(const std::string& bytes) {
  static constexpr char kDigits[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    if (i + 2 < bytes.size()) v |= static_cast<uint8_t>(bytes[i + 2]);
    out += kDigits[(v >> 18) & 63];
    out += kDigits[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kDigits[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kDigits[v & 63] : '=';
  }
  return out;
}

// ---- A run, as read from its folder -----------------------------------------------------------

struct Means {
  bool present = false;  // false: a category whose episodes were all unreachable
  int64_t episodes = 0;
  double success = 0, success_cow = 0, success_habitat = 0, spl = 0, soft_spl = 0;
  double distance_to_goal = 0, steps = 0, action_success_rate = 0;
  double ate = 0;
};

struct CategoryRow {
  std::string name;
  int64_t unreachable = 0;
  Means means;
};

struct Run {
  fs::path dir;
  std::string name;
  Json config;  // null without config.json
  std::string preset, method, prompts;
  std::string explorer;  // as the tables name it: FBE, random, python, a network file's stem
  std::string headline;
  int64_t episodes = 0, unreachable = 0;
  Means overall, class_balanced;
  std::vector<CategoryRow> categories;
  std::vector<std::pair<std::string, int64_t>> outcomes;
  bool has_episodes = false;
  std::vector<EpisodeResult> results;
  std::vector<fs::path> videos;
  std::vector<EpisodeTrajectory> trajectories;  // trajectories/, by episode index
};

// The means of summary.json (io/summary.hpp); success null: no episode counted.
Means parseMeans(const JsonFields& f) {
  Means m;
  m.episodes = f.integer("episodes", 0, std::numeric_limits<int64_t>::max());
  if (f.isNull("success")) return m;
  m.present = true;
  m.success = f.num("success");
  m.success_cow = f.num("success_cow");
  m.success_habitat = f.num("success_habitat");
  m.spl = f.num("spl");
  m.soft_spl = f.num("soft_spl");
  m.distance_to_goal = f.num("distance_to_goal");
  m.steps = f.num("steps");
  m.action_success_rate = f.num("action_success_rate");
  // Summaries written before the trajectory error was recorded have none: 0.
  m.ate = f.has("ate") ? f.num("ate") : 0.0;
  return m;
}

std::string configString(const Json& config, const char* section, const char* key,
                         const std::string& fallback) {
  if (!config.is_object()) return fallback;
  const Json* j = &config;
  if (section != nullptr) {
    if (!config.contains(section) || !config[section].is_object()) return fallback;
    j = &config[section];
  }
  if (!j->contains(key)) return fallback;
  const Json& v = (*j)[key];
  return v.is_string() ? v.get<std::string>() : v.dump();
}

// A network file reads as its stem (learned:data/explorers/hab-learn.safetensors: hab-learn), or
// as its training run's folder for the name cow.learn gives it (runs/x/explorer.safetensors: x);
// configs written before the explorer key existed are FBE runs.
std::string explorerName(const std::string& explorer) {
  constexpr std::string_view kLearned = "learned:";
  if (explorer == "fbe") return "FBE";
  if (!explorer.starts_with(kLearned)) return explorer;
  const fs::path file(explorer.substr(kLearned.size()));
  const fs::path folder = file.parent_path().filename();
  if (file.stem() == "explorer" && !folder.empty()) return folder.string();
  return file.stem().empty() ? explorer : file.stem().string();
}

Run readRun(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw Error(dir.string(), "is not a run folder");
  Run run;
  run.dir = dir;
  run.name =
      dir.filename().empty() ? dir.parent_path().filename().string() : dir.filename().string();
  if (run.name.empty() || run.name == ".") run.name = fs::absolute(dir).filename().string();

  const fs::path summary_path = dir / "summary.json";
  if (!fs::exists(summary_path))
    throw Error(summary_path.string(), "missing (not a cow eval run?)");
  const Json summary = readJsonFile(summary_path);
  const JsonFields top(summary, "", summary_path.string());
  constexpr int64_t kMost = std::numeric_limits<int64_t>::max();
  run.headline = top.str("headline_success");
  run.episodes = top.integer("episodes", 0, kMost);
  run.unreachable = top.integer("unreachable", 0, kMost);
  run.overall = parseMeans(top.object("overall"));
  run.class_balanced = parseMeans(top.object("class_balanced"));
  const Json& categories = top.array("categories");
  for (size_t i = 0; i < categories.size(); ++i) {
    const JsonFields c = top.element(categories[i], indexed("categories", i));
    run.categories.push_back(
        {c.str("category"), c.integer("unreachable", 0, kMost), parseMeans(c)});
  }
  const JsonFields failures = top.object("failures");
  for (const auto& [name, count] : failures.json().items())
    run.outcomes.emplace_back(name, failures.integer(name, 0, kMost));

  const fs::path config_path = dir / "config.json";
  if (fs::exists(config_path)) {
    run.config = readJsonFile(config_path);
    if (!run.config.is_object()) throw Error(config_path.string(), "not a JSON object");
  }
  run.preset = configString(run.config, nullptr, "preset", "unknown");
  // Configs written before the localizer key existed are oracle runs.
  run.method = configString(run.config, "localizer", "method", "oracle");
  run.prompts = configString(run.config, "localizer", "prompts", "openai");
  run.explorer = explorerName(configString(run.config, nullptr, "explorer", "fbe"));

  const fs::path episodes_path = dir / "episodes.jsonl";
  if (fs::exists(episodes_path)) {
    run.has_episodes = true;
    run.results = readEpisodes(episodes_path);
  }
  const fs::path videos = dir / "videos";
  if (fs::is_directory(videos))
    for (const fs::directory_entry& e : fs::directory_iterator(videos))
      if (e.is_regular_file() && e.path().extension() == ".mp4") run.videos.push_back(e.path());
  std::sort(run.videos.begin(), run.videos.end());
  const fs::path trajectories = dir / "trajectories";
  if (fs::is_directory(trajectories))
    for (const fs::directory_entry& e : fs::directory_iterator(trajectories))
      if (e.is_regular_file() && e.path().extension() == ".json")
        run.trajectories.push_back(parseTrajectory(readFileBytes(e.path()), e.path().string()));
  std::sort(
      run.trajectories.begin(), run.trajectories.end(),
      [](const EpisodeTrajectory& a, const EpisodeTrajectory& b) { return a.index < b.index; });
  return run;
}

// ---- SVG charts -------------------------------------------------------------------------------

struct Bar {
  std::string label;
  std::optional<double> value;  // none: nothing to draw ("-")
  std::string text;             // the value as printed next to the bar
  const char* cls = "bar";
};

// Horizontal bars from 0 to `max` (percent charts pass 100), with a value axis at the bottom.
std::string horizontalBars(std::string_view title, const std::vector<Bar>& bars, double max,
                           std::string_view axis_label) {
  const double left = 150, right = 60, top = 32, row = 22, width = 560;
  const double plot_w = width - left - right;
  const double height = top + row * static_cast<double>(bars.size()) + 48;
  const double bottom = top + row * static_cast<double>(bars.size());
  if (!(max > 0)) max = 1;
  std::string s = svgOpen(width, height, title);
  const double step = niceStep(max, 5);
  for (double t = 0; t <= max + 1e-9; t += step) {
    const double x = left + plot_w * t / max;
    s += svgLine(x, top, x, bottom, "grid");
    s += svgText(x, bottom + 14, num(t), "middle", "tick");
  }
  for (size_t i = 0; i < bars.size(); ++i) {
    const double y = top + row * static_cast<double>(i);
    s += svgText(left - 6, y + row / 2 + 4, bars[i].label, "end", "label");
    if (bars[i].value) {
      const double w = plot_w * std::clamp(*bars[i].value, 0.0, max) / max;
      s += "<rect x=\"" + px(left) + "\" y=\"" + px(y + 3) + "\" width=\"" + px(w) +
           "\" height=\"" + px(row - 6) + "\" class=\"" + bars[i].cls + "\"/>";
      s += svgText(left + w + 4, y + row / 2 + 4, bars[i].text, "start", "value");
    } else {
      s += svgText(left + 4, y + row / 2 + 4, "no episodes", "start", "value");
    }
  }
  s += svgLine(left, bottom, left + plot_w, bottom, "axis");
  s += svgLine(left, top, left, bottom, "axis");
  s += svgText(left + plot_w / 2, bottom + 34, axis_label, "middle", "axis-label");
  return s + "</svg>";
}

// A histogram of `values` over [0, max] in round-width bins, counts on the y axis.
std::string histogram(std::string_view title, const std::vector<double>& values, double max,
                      std::string_view x_label) {
  const double width = 560, height = 260, left = 50, right = 20, top = 32, bottom_margin = 50;
  const double plot_w = width - left - right, plot_h = height - top - bottom_margin;
  const double bottom = top + plot_h;
  std::string s = svgOpen(width, height, title);
  if (values.empty()) {
    s += svgText(width / 2, top + plot_h / 2, "no episodes", "middle", "label");
    return s + "</svg>";
  }
  for (double v : values) max = std::max(max, v);
  const double bin = niceStep(max, 10);
  const int bins = std::max(1, static_cast<int>(std::ceil(max / bin - 1e-9)) + (max == 0 ? 1 : 0));
  const double range = bin * bins;
  std::vector<int64_t> counts(static_cast<size_t>(bins), 0);
  for (double v : values)
    ++counts[static_cast<size_t>(std::clamp(static_cast<int>(v / bin), 0, bins - 1))];
  const int64_t top_count = *std::max_element(counts.begin(), counts.end());
  const double y_step = std::max(1.0, niceStep(static_cast<double>(top_count), 5));
  // Headroom above the tallest bar for its count.
  const double y_max = y_step * std::ceil((static_cast<double>(top_count) + 0.5) / y_step);
  for (double t = 0; t <= y_max + 1e-9; t += y_step) {
    const double y = bottom - plot_h * t / y_max;
    s += svgLine(left, y, left + plot_w, y, "grid");
    s += svgText(left - 6, y + 4, num(t), "end", "tick");
  }
  for (int i = 0; i < bins; ++i) {
    const double x = left + plot_w * i / bins;
    const double h = plot_h * static_cast<double>(counts[static_cast<size_t>(i)]) / y_max;
    s += "<rect x=\"" + px(x + 1) + "\" y=\"" + px(bottom - h) + "\" width=\"" +
         px(plot_w / bins - 2) + "\" height=\"" + px(h) + "\" class=\"bar\"><title>" +
         escape(num(bin * i) + " to " + num(bin * (i + 1)) + ": " +
                std::to_string(counts[static_cast<size_t>(i)])) +
         "</title></rect>";
    if (counts[static_cast<size_t>(i)] > 0)
      s += svgText(x + plot_w / bins / 2, bottom - h - 4,
                   std::to_string(counts[static_cast<size_t>(i)]), "middle", "value");
  }
  const int label_every = bins > 10 ? 2 : 1;
  for (int i = 0; i <= bins; i += label_every)
    s += svgText(left + plot_w * i / bins, bottom + 14, num(range * i / bins), "middle", "tick");
  s += svgLine(left, bottom, left + plot_w, bottom, "axis");
  s += svgLine(left, top, left, bottom, "axis");
  s += svgText(left + plot_w / 2, bottom + 34, x_label, "middle", "axis-label");
  s += "<text x=\"14\" y=\"" + px(top + plot_h / 2) + "\" text-anchor=\"middle\" " +
       "class=\"axis-label\" transform=\"rotate(-90 14 " + px(top + plot_h / 2) +
       ")\">episodes</text>";
  return s + "</svg>";
}

struct Point {
  std::string label;
  double x = 0, y = 0;  // percent
  int series = 0;       // the point's colour, one per explorer
};

constexpr int kSeriesColours = 6;

// CoW's Figure 5: 0..100 on both axes, the diagonal dashed, each point labelled.
std::string scatter(std::string_view title, const std::vector<Point>& points,
                    std::string_view x_label, std::string_view y_label) {
  const double size = 360, left = 60, top = 32, width = left + size + 160, height = top + size + 50;
  const double bottom = top + size;
  std::string s = svgOpen(width, height, title);
  for (int t = 0; t <= 100; t += 20) {
    const double x = left + size * t / 100, y = bottom - size * t / 100;
    s += svgLine(x, top, x, bottom, "grid");
    s += svgLine(left, y, left + size, y, "grid");
    s += svgText(x, bottom + 14, std::to_string(t), "middle", "tick");
    s += svgText(left - 6, y + 4, std::to_string(t), "end", "tick");
  }
  s += svgLine(left, bottom, left + size, top, "diagonal");
  s += svgLine(left, bottom, left + size, bottom, "axis");
  s += svgLine(left, top, left, bottom, "axis");
  for (const Point& p : points) {
    const double x = left + size * std::clamp(p.x, 0.0, 100.0) / 100;
    const double y = bottom - size * std::clamp(p.y, 0.0, 100.0) / 100;
    s += "<circle cx=\"" + px(x) + "\" cy=\"" + px(y) + "\" r=\"5\" class=\"point s" +
         std::to_string(p.series % kSeriesColours) + "\"><title>" +
         escape(p.label + ": " + fixed(p.x, 1) + ", " + fixed(p.y, 1)) + "</title></circle>";
    s += svgText(x + 8, y + 4, p.label, "start", "label");
  }
  s += svgText(left + size / 2, bottom + 34, x_label, "middle", "axis-label");
  s += "<text x=\"16\" y=\"" + px(top + size / 2) + "\" text-anchor=\"middle\" " +
       "class=\"axis-label\" transform=\"rotate(-90 16 " + px(top + size / 2) + ")\">" +
       escape(y_label) + "</text>";
  return s + "</svg>";
}

// A polyline of points already in the chart's pixels.
std::string svgPolyline(const std::vector<std::pair<double, double>>& points, const char* cls) {
  std::string list;
  for (const auto& [x, y] : points) list += (list.empty() ? "" : " ") + px(x) + "," + px(y);
  return "<polyline class=\"" + std::string(cls) + "\" points=\"" + list + "\"/>";
}

// The colour key under a trajectory chart: its series by name, each in its colour.
std::string pathKey(double x, double y, bool with_truth, const EpisodeTrajectory& t,
                    bool corrected) {
  return "<text x=\"" + px(x) + "\" y=\"" + px(y) + "\" class=\"label\">" +
         (with_truth ? "<tspan class=\"key-true\">true</tspan>, " : "") +
         "<tspan class=\"key-dead-reckoned\">dead reckoning</tspan>" +
         (corrected ? ", <tspan class=\"key-corrected\">" + escape(t.odometry) + "</tspan>" : "") +
         "</text>";
}

// A top-down plot of an episode's paths, metres, one scale on both axes (+x right, +z down,
// as the maps are drawn): the truth, dead reckoning, and the corrected estimate unless it is
// dead reckoning itself.
std::string pathsPlot(const EpisodeTrajectory& t) {
  const double size = 330, left = 44, top = 32, width = left + size + 16, height = top + size + 62;
  const double bottom = top + size;
  const bool corrected = t.odometry != "dead-reckoning";
  std::string s =
      svgOpen(width, height, "Episode " + t.episode_id + ": paths (ATE " + fixed(t.ate, 3) + " m)");
  if (t.truth.empty()) return s + "</svg>";
  double lo_x = t.truth[0].x, hi_x = lo_x, lo_z = t.truth[0].y, hi_z = lo_z;
  for (const auto* path : {&t.truth, &t.estimated, &t.dead_reckoned})
    for (const Vec2f& p : *path) {
      lo_x = std::min<double>(lo_x, p.x), hi_x = std::max<double>(hi_x, p.x);
      lo_z = std::min<double>(lo_z, p.y), hi_z = std::max<double>(hi_z, p.y);
    }
  const double span = std::max({hi_x - lo_x, hi_z - lo_z, 0.5}) * 1.08;
  const double x0 = 0.5 * (lo_x + hi_x) - span / 2, z0 = 0.5 * (lo_z + hi_z) - span / 2;
  const double scale = size / span, step = niceStep(span, 5);
  for (double v = std::ceil(x0 / step) * step; v <= x0 + span; v += step) {
    const double x = left + (v - x0) * scale;
    s += svgLine(x, top, x, bottom, "grid") + svgText(x, bottom + 14, num(v), "middle", "tick");
  }
  for (double v = std::ceil(z0 / step) * step; v <= z0 + span; v += step) {
    const double y = top + (v - z0) * scale;
    s += svgLine(left, y, left + size, y, "grid") + svgText(left - 4, y + 4, num(v), "end", "tick");
  }
  const auto plotted = [&](const std::vector<Vec2f>& path) {
    std::vector<std::pair<double, double>> points;
    for (const Vec2f& p : path)
      points.emplace_back(left + (p.x - x0) * scale, top + (p.y - z0) * scale);
    return points;
  };
  s += svgPolyline(plotted(t.dead_reckoned), "path-dead-reckoned");
  if (corrected) s += svgPolyline(plotted(t.estimated), "path-corrected");
  s += svgPolyline(plotted(t.truth), "path-true");
  s += svgText(left + size / 2, bottom + 32, "x (m) right, z (m) down", "middle", "axis-label");
  return s + pathKey(left, bottom + 50, true, t, corrected) + "</svg>";
}

// The position errors of an episode's estimates over its steps, metres.
std::string errorPlot(const EpisodeTrajectory& t) {
  const double left = 50, top = 32, plot_w = 330, plot_h = 200;
  const double width = left + plot_w + 16, height = top + plot_h + 62, bottom = top + plot_h;
  const bool corrected = t.odometry != "dead-reckoning";
  std::vector<double> dead, estimate;
  double most = 0.05;
  for (size_t i = 0; i < t.truth.size(); ++i) {
    dead.push_back(length(t.dead_reckoned[i] - t.truth[i]));
    estimate.push_back(length(t.estimated[i] - t.truth[i]));
    most = std::max({most, dead.back(), estimate.back()});
  }
  std::string s = svgOpen(width, height, "Episode " + t.episode_id + ": position error");
  const double step = niceStep(most, 4), top_value = step * std::ceil(most / step);
  const double steps = std::max(1.0, static_cast<double>(t.truth.size()) - 1);
  for (double v = 0; v <= top_value + 1e-9; v += step) {
    const double y = bottom - v / top_value * plot_h;
    s += svgLine(left, y, left + plot_w, y, "grid") +
         svgText(left - 4, y + 4, num(v), "end", "tick");
  }
  const double step_x = niceStep(steps, 5);
  for (double v = 0; v <= steps; v += step_x)
    s += svgText(left + v / steps * plot_w, bottom + 14, num(v), "middle", "tick");
  const auto plotted = [&](const std::vector<double>& values) {
    std::vector<std::pair<double, double>> points;
    for (size_t i = 0; i < values.size(); ++i)
      points.emplace_back(left + static_cast<double>(i) / steps * plot_w,
                          bottom - values[i] / top_value * plot_h);
    return points;
  };
  s += svgLine(left, bottom, left + plot_w, bottom, "axis") +
       svgLine(left, top, left, bottom, "axis");
  s += svgPolyline(plotted(dead), "path-dead-reckoned");
  if (corrected) s += svgPolyline(plotted(estimate), "path-corrected");
  s += svgText(left + plot_w / 2, bottom + 32, "step; distance from the true position (m)",
               "middle", "axis-label");
  return s + pathKey(left, bottom + 50, false, t, corrected) + "</svg>";
}

// ---- HTML sections ----------------------------------------------------------------------------

std::string meansCells(const Means& m) {
  if (!m.present) return "<td>-</td><td>-</td><td>-</td><td>-</td><td>-</td><td>-</td>";
  return "<td>" + percent(m.success) + "</td><td>" + percent(m.spl) + "</td><td>" +
         percent(m.soft_spl) + "</td><td>" + fixed(m.distance_to_goal, 2) + "</td><td>" +
         fixed(m.steps, 1) + "</td><td>" + percent(m.action_success_rate) + "</td>";
}

// The headline row of summary.md: Episodes, Success, SPL, SoftSPL, DTG, Success CoW, Success
// Habitat, Steps, Action success, ATE.
std::string headlineCells(const Means& m) {
  return "<td>" + std::to_string(m.episodes) + "</td><td>" + percent(m.success) + "</td><td>" +
         percent(m.spl) + "</td><td>" + percent(m.soft_spl) + "</td><td>" +
         fixed(m.distance_to_goal, 2) + "</td><td>" + percent(m.success_cow) + "</td><td>" +
         percent(m.success_habitat) + "</td><td>" + fixed(m.steps, 1) + "</td><td>" +
         percent(m.action_success_rate) + "</td><td>" + fixed(m.ate, 3) + "</td>";
}

constexpr const char* kHeadlineHeader =
    "<th>Episodes</th><th>Success (%)</th><th>SPL (%)</th><th>SoftSPL (%)</th><th>DTG (m)</th>"
    "<th>Success CoW (%)</th><th>Success Habitat (%)</th><th>Steps</th>"
    "<th>Action success (%)</th><th>ATE (m)</th>";

std::string comparisonTable(const std::vector<Run>& runs) {
  std::string h =
      "<table class=\"summary\"><thead><tr><th>Run</th><th>Preset</th>"
      "<th>Localizer</th><th>Prompts</th><th>Explorer</th><th>Mean</th>";
  h += kHeadlineHeader;
  h += "</tr></thead><tbody>";
  for (const Run& r : runs) {
    h += "<tr><th rowspan=\"2\" scope=\"rowgroup\">" + escape(r.name) + "</th><td class=\"text\" " +
         "rowspan=\"2\">" + escape(r.preset) + "</td><td class=\"text\" rowspan=\"2\">" +
         escape(r.method) + "</td><td class=\"text\" rowspan=\"2\">" + escape(r.prompts) +
         "</td><td class=\"text\" rowspan=\"2\">" + escape(r.explorer) +
         "</td><th scope=\"row\">overall</th>" + headlineCells(r.overall) + "</tr>";
    h += "<tr><th scope=\"row\">class-balanced</th>" + headlineCells(r.class_balanced) + "</tr>";
  }
  return h + "</tbody></table>";
}

// Runs of the two presets with the same localizer, prompts and explorer, paired in the order
// given; each explorer has its colour, so FBE's points stand beside the learned explorers'.
std::string figure5(const std::vector<Run>& runs) {
  using Key = std::tuple<std::string, std::string, std::string>;
  std::map<Key, std::pair<std::vector<const Run*>, std::vector<const Run*>>> groups;
  std::vector<Key> order;
  std::vector<std::string> explorers;  // in order of appearance: the colour series
  for (const Run& r : runs) {
    const Key key{r.method, r.prompts, r.explorer};
    if (groups.count(key) == 0) order.push_back(key);
    auto& g = groups[key];
    if (r.preset == "habitat-like") g.first.push_back(&r);
    if (r.preset == "robothor-like") g.second.push_back(&r);
  }
  std::vector<Point> points;
  std::string rows;
  for (const Key& key : order) {
    const auto& [habitat, robothor] = groups[key];
    const auto& [method, prompts, explorer] = key;
    const size_t n = std::min(habitat.size(), robothor.size());
    if (n == 0) continue;
    auto series = std::find(explorers.begin(), explorers.end(), explorer);
    if (series == explorers.end()) series = explorers.insert(explorers.end(), explorer);
    for (size_t i = 0; i < n; ++i) {
      std::string label = method + " / " + prompts + " / " + explorer;
      if (n > 1) label += " #" + std::to_string(i + 1);
      points.push_back({label, 100 * habitat[i]->overall.spl, 100 * robothor[i]->overall.spl,
                        static_cast<int>(series - explorers.begin())});
      rows += "<tr><th scope=\"row\">" + escape(label) + "</th><td class=\"text\">" +
              escape(habitat[i]->name) + "</td><td>" + percent(habitat[i]->overall.spl) +
              "</td><td class=\"text\">" + escape(robothor[i]->name) + "</td><td>" +
              percent(robothor[i]->overall.spl) + "</td></tr>";
    }
  }
  std::string h = "<h2>SPL across presets (CoW's Figure 5)</h2>";
  if (points.empty())
    return h + "<p class=\"note\">No pair of runs to compare: the scatter needs a habitat-like " +
           "and a robothor-like run with the same localizer method, prompts and explorer.</p>";
  h += "<p class=\"note\">One point per localizer, prompt set and explorer (a colour per "
       "explorer): its overall SPL on habitat-like (x) and on robothor-like (y).</p>";
  h += "<div class=\"charts\">" + scatter("SPL, habitat-like vs robothor-like", points,
                                          "SPL on habitat-like (%)", "SPL on robothor-like (%)");
  h += "<table class=\"pairs\"><thead><tr><th>Localizer / prompts / explorer</th>"
       "<th>habitat-like run</th><th>SPL (%)</th><th>robothor-like run</th><th>SPL (%)</th>"
       "</tr></thead><tbody>" +
       rows + "</tbody></table></div>";
  return h;
}

std::string configTable(const Run& r) {
  std::vector<std::pair<std::string, std::string>> rows;
  rows.reserve(24);
  auto add = [&rows](std::string key, std::string value) {
    rows.push_back({std::move(key), std::move(value)});
  };
  const Json& c = r.config;
  auto get = [&](const char* section, const char* key) {
    return configString(c, section, key, "-");
  };
  add("folder", r.dir.string());
  add("preset", r.preset);
  add("localizer", r.method);
  add("prompts", r.prompts);
  add("explorer", configString(c, nullptr, "explorer", "fbe"));
  if (r.method != "oracle") {
    add("precision", get("localizer", "precision"));
    const std::string weights = get("localizer", "weights");
    add("CLIP weights", weights == "" ? "the cache's default" : weights);
  }
  add("headline success", r.headline);
  add("episodes",
      std::to_string(r.episodes) + " (" + std::to_string(r.unreachable) + " unreachable)");
  add("batch", get(nullptr, "batch_size"));
  add("max steps", get(nullptr, "max_steps"));
  add("seed", get(nullptr, "seed"));
  add("threads", get(nullptr, "threads"));
  add("camera", get("camera", "width") + " x " + get("camera", "height") + ", " +
                    get("camera", "hfov_deg") + " deg");
  add("actions", get("actions", "forward_m") + " m, " + get("actions", "turn_deg") + " deg");
  add("collision", get(nullptr, "collision"));
  add("actuation noise", get(nullptr, "actuation_noise"));
  add("success distance", get(nullptr, "success_distance_m") + " m (CoW), " +
                              get(nullptr, "habitat_success_distance_m") + " m (Habitat)");
  add("map cell", get(nullptr, "map_cell_m") + " m");
  std::string h;
  if (c.is_null()) h += "<p class=\"note\">No config.json in this run.</p>";
  // Two key/value pairs a line keeps the table compact.
  h += "<table class=\"config\"><tbody>";
  for (size_t i = 0; i < rows.size(); i += 2) {
    h += "<tr>";
    for (size_t k = i; k < std::min(i + 2, rows.size()); ++k)
      h += "<th>" + escape(rows[k].first) + "</th><td>" + escape(rows[k].second) + "</td>";
    h += "</tr>";
  }
  return h + "</tbody></table>";
}

std::string categoryTable(const Run& r) {
  std::string h =
      "<table class=\"categories\"><thead><tr><th>Category</th><th>Episodes</th>"
      "<th>Success (%)</th><th>SPL (%)</th><th>SoftSPL (%)</th><th>DTG (m)</th><th>Steps</th>"
      "<th>Action success (%)</th><th>Unreachable</th></tr></thead><tbody>";
  for (const CategoryRow& c : r.categories)
    h += "<tr><th scope=\"row\">" + escape(c.name) + "</th><td>" +
         std::to_string(c.means.episodes) + "</td>" + meansCells(c.means) + "<td>" +
         std::to_string(c.unreachable) + "</td></tr>";
  return h + "</tbody></table>";
}

// A link from the page in `page_dir` to `file`.
std::string relativeHref(const fs::path& file, const fs::path& page_dir) {
  return fs::absolute(file)
      .lexically_normal()
      .lexically_relative(fs::absolute(page_dir).lexically_normal())
      .generic_string();
}

// The failure reasons, in the order the failure tables list them.
constexpr FailureReason kFailureReasons[] = {
    FailureReason::kStepLimit, FailureReason::kStoppedFar, FailureReason::kStoppedNotVisible,
    FailureReason::kUnreachable, FailureReason::kInvalidStart};

// The median of `values` (the mean of the middle two for an even count); NaN when empty.
double median(std::vector<double> values) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

std::string fixedOrDash(double v, int decimals) {
  return std::isfinite(v) ? fixed(v, decimals) : "-";
}

// Every run's episodes by outcome, side by side (from episodes.jsonl).
std::string failureComparison(const std::vector<Run>& runs) {
  std::string h =
      "<h2>Failures</h2><table class=\"summary\"><thead><tr><th>Run</th><th>Preset</th>"
      "<th>Episodes</th><th>success</th>";
  for (const FailureReason reason : kFailureReasons)
    h += "<th>" + escape(toString(reason)) + "</th>";
  h += "</tr></thead><tbody>";
  for (const Run& r : runs) {
    h += "<tr><th scope=\"row\">" + escape(r.name) + "</th><td class=\"text\">" + escape(r.preset) +
         "</td>";
    if (!r.has_episodes) {
      h += "<td colspan=\"" + std::to_string(2 + std::size(kFailureReasons)) +
           "\">no episodes.jsonl</td></tr>";
      continue;
    }
    int64_t succeeded = 0;
    for (const EpisodeResult& e : r.results) succeeded += e.failure_reason == FailureReason::kNone;
    h += "<td>" + std::to_string(r.results.size()) + "</td><td>" + std::to_string(succeeded) +
         "</td>";
    for (const FailureReason reason : kFailureReasons) {
      const auto n = std::count_if(r.results.begin(), r.results.end(), [&](const EpisodeResult& e) {
        return e.failure_reason == reason;
      });
      h += "<td>" + std::to_string(n) + "</td>";
    }
    h += "</tr>";
  }
  return h + "</tbody></table>";
}

// A run's failed episodes by reason: how many, how far from the goal they ended and after how
// many steps, how often the policy fell back in them, and the first few of each (linked to
// their videos where the run has them); then the histogram of their distances to the goal.
std::string failureAnalysis(const Run& r, const fs::path& page_dir) {
  constexpr size_t kFirst = 4;
  std::string h = "<h3>Failure analysis</h3>";
  if (!r.has_episodes) return h + "<p class=\"note\">No episodes.jsonl in this run.</p>";
  h += "<table class=\"failures\"><thead><tr><th>Reason</th><th>Episodes</th><th>Share (%)</th>"
       "<th>Median DTG (m)</th><th>Median steps</th><th>With a goal-frontier fallback</th>"
       "<th>With a map reset</th><th>First episodes</th></tr></thead><tbody>";
  VideoConfig videos;  // where the run's recorder wrote them
  videos.dir = r.dir / "videos";
  const auto has = [](const EpisodeResult& e, PolicyFallback f) {
    return e.fallbacks[static_cast<size_t>(f)] > 0;
  };
  std::vector<double> failure_distance;
  for (const FailureReason reason : kFailureReasons) {
    std::vector<double> distances, steps;
    int64_t goal_frontiers = 0, map_resets = 0;
    std::string first;
    for (const EpisodeResult& e : r.results) {
      if (e.failure_reason != reason) continue;
      if (std::isfinite(e.distance_to_goal)) distances.push_back(e.distance_to_goal);
      steps.push_back(e.steps);
      goal_frontiers += has(e, PolicyFallback::kGoalFrontier);
      map_resets += has(e, PolicyFallback::kMapReset);
      if (steps.size() > kFirst) continue;
      const fs::path video = episodeVideoPath(videos, e.index);
      const bool linked = std::any_of(r.videos.begin(), r.videos.end(), [&](const fs::path& v) {
        return v.filename() == video.filename();
      });
      if (!first.empty()) first += ", ";
      first += linked ? "<a href=\"" + escape(relativeHref(video, page_dir)) + "\">" +
                            escape(e.episode_id) + "</a>"
                      : escape(e.episode_id);
    }
    if (steps.empty()) continue;
    if (steps.size() > kFirst) first += ", ...";
    if (reason != FailureReason::kUnreachable && reason != FailureReason::kInvalidStart)
      failure_distance.insert(failure_distance.end(), distances.begin(), distances.end());
    const double share = static_cast<double>(steps.size()) / static_cast<double>(r.results.size());
    h += "<tr><th scope=\"row\">" + escape(toString(reason)) + "</th><td>" +
         std::to_string(steps.size()) + "</td><td>" + percent(share) + "</td><td>" +
         fixedOrDash(median(distances), 2) + "</td><td>" + fixedOrDash(median(steps), 0) +
         "</td><td>" + std::to_string(goal_frontiers) + "</td><td>" + std::to_string(map_resets) +
         "</td><td class=\"text\">" + first + "</td></tr>";
  }
  h += "</tbody></table>";
  h += "<p class=\"note\">DTG: geodesic distance from the final position to the nearest goal view "
       "point. Fallbacks: the policy found no path to its goal target and headed for the frontier "
       "nearest the goal, or found nothing reachable and reset its map (the result line's "
       "goal_frontiers and map_resets).</p>";
  h += "<div class=\"charts\">" +
       histogram("Distance to goal at failure", failure_distance, 0,
                 "distance to goal (m), failed reachable episodes") +
       "</div>";
  return h;
}

// How far the agent's belief drifted: the trajectory error over the run's episodes, then for
// each recorded episode its paths, its errors over the steps and, with slam, its map from the
// same keyframes without and with correction.
std::string driftSection(const Run& r) {
  if (r.trajectories.empty()) return "";
  std::vector<double> ate;
  for (const EpisodeResult& e : r.results)
    if (!e.unreachable()) ate.push_back(e.ate);
  std::sort(ate.begin(), ate.end());
  const auto rank = [&](double q) {
    return ate.empty() ? std::nan("")
                       : ate[static_cast<size_t>(q * static_cast<double>(ate.size() - 1) + 0.5)];
  };
  std::string h = "<h3>Odometry and drift</h3><p class=\"note\">Odometry " +
                  escape(r.trajectories.front().odometry) +
                  ". Absolute trajectory error (ATE: the RMSE of the position the agent believed "
                  "it acted from) over " +
                  std::to_string(ate.size()) + " episodes: median " + fixedOrDash(median(ate), 3) +
                  " m, 90th percentile " + fixedOrDash(rank(0.9), 3) + " m, largest " +
                  fixedOrDash(rank(1.0), 3) + " m.</p>";
  for (const EpisodeTrajectory& t : r.trajectories) {
    h += "<div class=\"charts\">" + pathsPlot(t) + errorPlot(t) + "</div>";
    const fs::path map = trajectoryMapPath(r.dir / "trajectories", t.index);
    if (fs::is_regular_file(map))
      h += "<p class=\"note\">Episode " + escape(t.episode_id) +
           ": the map made from its keyframes at their dead-reckoned poses (left) and at their "
           "corrected ones (right), the true path in green.</p><img class=\"map\" alt=\"" +
           escape(map.filename().string()) + "\" src=\"data:image/png;base64," +
           base64(readFileBytes(map)) + "\">";
  }
  return h;
}

std::string runSection(const Run& r, const fs::path& page_dir) {
  std::string h = "<section class=\"run\"><h2>" + escape(r.name) + "</h2>";
  h += "<h3>Configuration</h3>" + configTable(r);

  h += "<h3>Summary</h3><table class=\"summary\"><thead><tr><th>Mean</th>";
  h += kHeadlineHeader;
  h += "</tr></thead><tbody><tr><th scope=\"row\">overall</th>" + headlineCells(r.overall) +
       "</tr><tr><th scope=\"row\">class-balanced</th>" + headlineCells(r.class_balanced) +
       "</tr></tbody></table>";
  h += "<p class=\"note\">Success and SPL use the headline definition (" + escape(r.headline) +
       "); class-balanced is the mean over categories of the per-category means. DTG: geodesic "
       "distance from the final position to the nearest goal view point.</p>";

  h += "<h3>Per category</h3>" + categoryTable(r);
  std::vector<Bar> spl, success;
  for (const CategoryRow& c : r.categories) {
    const bool p = c.means.present;
    spl.push_back({c.name, p ? std::optional(100 * c.means.spl) : std::nullopt,
                   p ? percent(c.means.spl) : ""});
    success.push_back({c.name, p ? std::optional(100 * c.means.success) : std::nullopt,
                       p ? percent(c.means.success) : ""});
  }
  h += "<div class=\"charts\">" + horizontalBars("SPL per category", spl, 100, "SPL (%)") +
       horizontalBars("Success per category", success, 100, "Success (%)") + "</div>";

  h += "<h3>Episodes</h3>";
  if (!r.has_episodes) {
    h += "<p class=\"note\">No episodes.jsonl in this run: no histograms.</p>";
  } else {
    std::vector<double> steps;
    for (const EpisodeResult& e : r.results)
      if (!e.unreachable()) steps.push_back(e.steps);
    double max_steps = 0;
    if (r.config.is_object() && r.config.contains("max_steps") && r.config["max_steps"].is_number())
      max_steps = r.config["max_steps"].get<double>();
    h += "<div class=\"charts\">" +
         histogram("Episode length", steps, max_steps, "steps (reachable episodes)") + "</div>";
  }

  h += "<h3>Outcomes</h3><div class=\"charts\"><table class=\"outcomes\"><thead><tr>"
       "<th>Outcome</th><th>Episodes</th></tr></thead><tbody>";
  std::vector<Bar> bars;
  double max_count = 0;
  for (const auto& [name, count] : r.outcomes) {
    h += "<tr><th scope=\"row\">" + escape(name) + "</th><td>" + std::to_string(count) +
         "</td></tr>";
    bars.push_back({name, static_cast<double>(count), std::to_string(count),
                    name == "success" ? "bar-ok" : "bar"});
    max_count = std::max(max_count, static_cast<double>(count));
  }
  h += "</tbody></table>";
  const double step = niceStep(max_count, 5);
  h += horizontalBars("Outcomes", bars, step * std::ceil(max_count / step), "episodes") + "</div>";
  h += failureAnalysis(r, page_dir);
  h += driftSection(r);

  if (!r.videos.empty()) {
    h += "<h3>Videos</h3><div class=\"videos\">";
    for (const fs::path& video : r.videos) {
      const std::string href = relativeHref(video, page_dir);
      const fs::path thumb = fs::path(video).replace_extension(".png");
      h += "<a href=\"" + escape(href) + "\">";
      if (fs::is_regular_file(thumb))
        h += "<img alt=\"" + escape(video.filename().string()) + "\" src=\"data:image/png;base64," +
             base64(readFileBytes(thumb)) + "\">";
      h += escape(video.filename().string()) + "</a>";
    }
    h += "</div>";
  }
  return h + "</section>";
}

}  // namespace

std::string runReportHtml(const std::vector<fs::path>& run_dirs, const fs::path& page_dir) {
  if (run_dirs.empty()) throw Error("report", "no run folder given");
  std::vector<Run> runs;
  for (const fs::path& dir : run_dirs) runs.push_back(readRun(dir));

  std::string h = "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>";
  h += runs.size() == 1 ? "cow report: " + escape(runs[0].name) : std::string("cow report");
  h += "</title><style>";
  h += html::kStyle;
  h += "</style></head><body><main><h1>ObjectNav evaluation report</h1>";
  h += "<p class=\"note\">" + std::to_string(runs.size()) + (runs.size() == 1 ? " run" : " runs") +
       ". Success, SPL, SoftSPL and action success in percent; DTG in metres.</p>";
  h += "<h2>Summary</h2>" + comparisonTable(runs);
  h += failureComparison(runs);
  h += figure5(runs);
  for (const Run& r : runs) h += runSection(r, page_dir);
  return h + "</main></body></html>\n";
}

void writeRunReport(const std::vector<fs::path>& runs, const fs::path& out) {
  const fs::path dir = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  const std::string html = runReportHtml(runs, dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  std::ofstream file(out, std::ios::binary | std::ios::trunc);
  if (!file) throw Error(out.string(), "cannot open for writing");
  file << html;
  file.flush();
  if (!file) throw Error(out.string(), "write failed");
}

}  // namespace cow
