#include "io/profile_report.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <string_view>
#include <vector>

#include "engine/error.hpp"
#include "io/html.hpp"
#include "io/summary.hpp"
#include "json/json.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;
using html::escape;
using html::num;
using html::px;
using html::svgLine;
using html::svgOpen;
using html::svgText;

struct SystemFigures {
  std::string name;
  double share = 0, items_per_s = 0, ms_per_call = 0;
};

// One configuration, as its profile.jsonl line gives it.
struct Row {
  int64_t threads = 0, batch = 0, ticks = 0, houses = 0, warmup_houses = 0;
  double seconds = 0, steps_per_s = 0, bytes_per_slot = 0, resident_bytes = 0;
  double ms_per_house = 0, house_share = 0, outside_share = 0;
  std::vector<SystemFigures> systems;
  std::vector<std::pair<std::string, double>> columns;  // bytes per slot, largest first
  std::string preset, localizer, explorer, processor;
  int64_t hardware_threads = 0;
};

std::vector<Row> parseRows(const std::string& jsonl, const std::string& source) {
  std::vector<Row> rows;
  std::string_view rest = jsonl;
  for (int64_t number = 1; !rest.empty(); ++number) {
    const size_t end = std::min(rest.find('\n'), rest.size());
    const std::string_view text = rest.substr(0, end);
    rest.remove_prefix(std::min(end + 1, rest.size()));
    if (text.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    const std::string where = source + ": line " + std::to_string(number);
    const Json j = parseJson(text, where);
    const JsonFields f(j, "", where);
    constexpr int64_t kMost = int64_t{1} << 40;
    Row r;
    r.threads = f.integer("threads", 1, 4096);
    r.batch = f.integer("batch", 1, kMost);
    r.ticks = f.integer("ticks", 0, kMost);
    r.houses = f.integer("houses_prepared", 0, kMost);
    r.warmup_houses = f.integer("warmup_houses_prepared", 0, kMost);
    r.seconds = f.num("seconds");
    r.steps_per_s = f.num("steps_per_s");
    r.bytes_per_slot = f.num("bytes_per_slot");
    r.resident_bytes = f.num("resident_bytes");
    r.ms_per_house = f.num("ms_per_house");
    r.house_share = f.num("house_wait_share");
    r.outside_share = f.num("outside_steps_share");
    r.preset = f.str("preset");
    r.localizer = f.str("localizer");
    r.explorer = f.str("explorer");
    r.processor = f.str("processor");
    r.hardware_threads = f.integer("hardware_threads", 0, 4096);
    const Json& systems = f.array("systems");
    for (size_t i = 0; i < systems.size(); ++i) {
      const JsonFields s = f.element(systems[i], "systems[" + std::to_string(i) + "]");
      r.systems.push_back(
          {s.str("name"), s.num("share"), s.num("items_per_s"), s.num("ms_per_call")});
    }
    const Json& columns = f.array("columns");
    for (size_t i = 0; i < columns.size(); ++i) {
      const JsonFields c = f.element(columns[i], "columns[" + std::to_string(i) + "]");
      r.columns.emplace_back(c.str("name"), c.num("bytes_per_slot"));
    }
    rows.push_back(std::move(r));
  }
  if (rows.empty()) throw Error(source, "holds no configuration");
  return rows;
}

std::string configurationName(const Row& r) {
  return std::to_string(r.threads) + (r.threads == 1 ? " thread" : " threads") + ", batch " +
         std::to_string(r.batch);
}

// Every system any row ran, in the order they first appear, then "other" (outside the steps).
std::vector<std::string> systemNames(const std::vector<Row>& rows) {
  std::vector<std::string> names;
  for (const Row& r : rows)
    for (const SystemFigures& s : r.systems)
      if (std::find(names.begin(), names.end(), s.name) == names.end()) names.push_back(s.name);
  return names;
}

// Steps/s against batch size, the batches evenly spaced on a log scale, a line per thread count.
std::string throughputChart(const std::vector<Row>& rows) {
  std::set<int64_t> batch_set;
  std::map<int64_t, std::vector<const Row*>> by_threads;
  double max_sps = 0;
  for (const Row& r : rows) {
    batch_set.insert(r.batch);
    by_threads[r.threads].push_back(&r);
    max_sps = std::max(max_sps, r.steps_per_s);
  }
  const std::vector<int64_t> batches(batch_set.begin(), batch_set.end());
  const double left = 70, right = 110, top = 36, plot_w = 380, plot_h = 240;
  const double width = left + plot_w + right, height = top + plot_h + 52;
  const double bottom = top + plot_h;
  const double step = html::niceStep(max_sps * 1.1, 5);
  const double y_max = std::max(step, std::ceil(max_sps * 1.1 / step) * step);
  const double lo = std::log2(static_cast<double>(batches.front()));
  const double hi = std::log2(static_cast<double>(batches.back()));
  const auto x_of = [&](int64_t batch) {
    if (hi <= lo) return left + plot_w / 2;
    return left + 20 + (plot_w - 40) * (std::log2(static_cast<double>(batch)) - lo) / (hi - lo);
  };
  const auto y_of = [&](double sps) { return bottom - plot_h * sps / y_max; };
  std::string s = svgOpen(width, height, "Steps per second against batch size");
  for (double t = 0; t <= y_max + 1e-9; t += step) {
    s += svgLine(left, y_of(t), left + plot_w, y_of(t), "grid");
    s += svgText(left - 6, y_of(t) + 4, num(t), "end", "tick");
  }
  for (int64_t b : batches) s += svgText(x_of(b), bottom + 16, std::to_string(b), "middle", "tick");
  int series = 0;
  for (const auto& [threads, points] : by_threads) {
    std::string cls = std::to_string(1 + series % 5);
    cls.insert(0, 1, 's');
    std::vector<const Row*> sorted = points;
    std::sort(sorted.begin(), sorted.end(),
              [](const Row* a, const Row* b) { return a->batch < b->batch; });
    std::string path;
    for (const Row* r : sorted) {
      if (!path.empty()) path += ' ';
      path += px(x_of(r->batch)) + "," + px(y_of(r->steps_per_s));
    }
    s += "<polyline points=\"" + path + "\" class=\"series " + cls + "\"/>";
    for (const Row* r : sorted) {
      s += "<circle cx=\"" + px(x_of(r->batch)) + "\" cy=\"" + px(y_of(r->steps_per_s)) +
           "\" r=\"4\" class=\"point " + cls + "\"/>";
      s += svgText(x_of(r->batch), y_of(r->steps_per_s) - 8, formatFixed(r->steps_per_s, 0),
                   "middle", "value");
    }
    const double key_y = top + 14 + 20.0 * series;
    s += "<circle cx=\"" + px(left + plot_w + 20) + "\" cy=\"" + px(key_y - 4) +
         "\" r=\"4\" class=\"point " + cls + "\"/>";
    s += svgText(left + plot_w + 30, key_y,
                 std::to_string(threads) + (threads == 1 ? " thread" : " threads"), "start",
                 "label");
    ++series;
  }
  s += svgLine(left, bottom, left + plot_w, bottom, "axis");
  s += svgLine(left, top, left, bottom, "axis");
  s += svgText(left + plot_w / 2, bottom + 38, "batch size (episodes stepped together)", "middle",
               "axis-label");
  s += "<text transform=\"translate(18," + px(top + plot_h / 2) +
       ") rotate(-90)\" text-anchor=\"middle\" class=\"axis-label\">steps/s</text>";
  return s + "</svg>";
}

// Each configuration's wall time as one bar, stacked by system (share of the measured time),
// with what ran outside the steps last.
std::string sharesChart(const std::vector<Row>& rows, const std::vector<std::string>& names) {
  const double left = 150, top = 36, row_h = 24, plot_w = 400;
  const double legend_rows = std::ceil(static_cast<double>(names.size() + 1) / 4.0);
  const double bottom = top + row_h * static_cast<double>(rows.size());
  const double width = left + plot_w + 30, height = bottom + 40 + 20 * legend_rows;
  std::string s = svgOpen(width, height, "Where a tick's wall time goes, by system");
  for (int t = 0; t <= 100; t += 20) {
    const double x = left + plot_w * t / 100.0;
    s += svgLine(x, top, x, bottom, "grid");
    s += svgText(x, bottom + 14, std::to_string(t) + "%", "middle", "tick");
  }
  const auto segment = [&](double x, double y, double w, size_t colour, const std::string& tip) {
    return "<rect x=\"" + px(x) + "\" y=\"" + px(y) + "\" width=\"" + px(std::max(0.0, w)) +
           "\" height=\"" + px(row_h - 6) + "\" class=\"seg c" + std::to_string(colour % 10) +
           "\"><title>" + escape(tip) + "</title></rect>";
  };
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    const double y = top + row_h * static_cast<double>(i) + 3;
    s += svgText(left - 6, y + row_h / 2 + 1, configurationName(r), "end", "label");
    double x = left;
    for (const SystemFigures& f : r.systems) {
      const size_t colour =
          static_cast<size_t>(std::find(names.begin(), names.end(), f.name) - names.begin());
      const double w = plot_w * f.share;
      s += segment(x, y, w, colour, f.name + ": " + formatPercent(f.share) + "%");
      x += w;
    }
    s += "<rect x=\"" + px(x) + "\" y=\"" + px(y) + "\" width=\"" +
         px(std::max(0.0, plot_w * r.outside_share)) + "\" height=\"" + px(row_h - 6) +
         "\" class=\"seg other\"><title>outside the steps: " + formatPercent(r.outside_share) +
         "%</title></rect>";
  }
  s += svgLine(left, bottom, left + plot_w, bottom, "axis");
  for (size_t k = 0; k <= names.size(); ++k) {
    const double x = 20 + 140.0 * static_cast<double>(k % 4);
    const double y = bottom + 34 + 20.0 * static_cast<double>(k / 4);
    const bool other = k == names.size();
    s += "<rect x=\"" + px(x) + "\" y=\"" + px(y - 10) + "\" width=\"12\" height=\"12\" class=\"" +
         (other ? std::string("seg other") : "seg c" + std::to_string(k % 10)) + "\"/>";
    s += svgText(x + 18, y, other ? "outside the steps" : names[k], "start", "label");
  }
  return s + "</svg>";
}

// A rate with an SI prefix: "37.1 M".
std::string rate(double per_second) {
  const char* prefixes[] = {"", " k", " M", " G"};
  int k = 0;
  while (per_second >= 1000 && k < 3) {
    per_second /= 1000;
    ++k;
  }
  return formatFixed(per_second, per_second < 10 && k > 0 ? 2 : 1) + prefixes[k];
}

std::string configurationsTable(const std::vector<Row>& rows) {
  std::string h =
      "<table><thead><tr><th>threads</th><th>batch</th><th>steps/s</th><th>ticks</th>"
      "<th>MB per slot (agent table)</th><th>resident MB (process)</th><th>houses prepared "
      "(warm-up + measured)</th><th>ms per house</th><th>waiting for houses (share)</th>"
      "<th>outside the steps (share)</th></tr></thead><tbody>";
  for (const Row& r : rows)
    h += "<tr><td>" + std::to_string(r.threads) + "</td><td>" + std::to_string(r.batch) +
         "</td><td>" + formatFixed(r.steps_per_s, 1) + "</td><td>" + std::to_string(r.ticks) +
         "</td><td>" + formatFixed(r.bytes_per_slot / 1e6, 3) + "</td><td>" +
         formatFixed(r.resident_bytes / 1e6, 0) + "</td><td>" + std::to_string(r.warmup_houses) +
         " + " + std::to_string(r.houses) + "</td><td>" + formatFixed(r.ms_per_house, 0) +
         "</td><td>" + formatPercent(r.house_share) + "%</td><td>" +
         formatPercent(r.outside_share) + "%</td></tr>";
  return h + "</tbody></table>";
}

// A row per system, a column per configuration: share, time per call, items per second.
std::string systemsTable(const std::vector<Row>& rows, const std::vector<std::string>& names) {
  std::string h = "<table><thead><tr><th>system</th>";
  for (const Row& r : rows) h += "<th>" + escape(configurationName(r)) + "</th>";
  h += "</tr></thead><tbody>";
  for (const std::string& n : names) {
    h += "<tr><th>" + escape(n) + "</th>";
    for (const Row& r : rows) {
      const auto f = std::find_if(r.systems.begin(), r.systems.end(),
                                  [&](const SystemFigures& x) { return x.name == n; });
      if (f == r.systems.end()) {
        h += "<td>-</td>";
        continue;
      }
      h += "<td>" + formatPercent(f->share) + "%<br><span class=\"small\">" +
           formatFixed(f->ms_per_call, 2) + " ms, " + rate(f->items_per_s) + "/s</span></td>";
    }
    h += "</tr>";
  }
  return h + "</tbody></table>";
}

// The agent table's columns by size (the first configuration's: every one has the same
// columns), those under 1% of the slot together.
std::string memoryTable(const Row& r) {
  double total = 0;
  for (const auto& [name, bytes] : r.columns) total += bytes;
  std::string h =
      "<table><thead><tr><th>column</th><th>kB per slot</th><th>share</th></tr>"
      "</thead><tbody>";
  double rest = 0;
  int64_t rest_count = 0;
  for (const auto& [name, bytes] : r.columns) {
    if (total > 0 && bytes < 0.01 * total) {
      rest += bytes;
      ++rest_count;
      continue;
    }
    h += "<tr><th>" + escape(name) + "</th><td>" + formatFixed(bytes / 1e3, 1) + "</td><td>" +
         formatPercent(total > 0 ? bytes / total : 0) + "%</td></tr>";
  }
  if (rest_count > 0)
    h += "<tr><th>" + std::to_string(rest_count) + " smaller columns</th><td>" +
         formatFixed(rest / 1e3, 1) + "</td><td>" + formatPercent(total > 0 ? rest / total : 0) +
         "%</td></tr>";
  h += "<tr><th>total</th><td>" + formatFixed(total / 1e3, 1) + "</td><td>100.0%</td></tr>";
  return h + "</tbody></table>";
}

constexpr const char* kProfileStyle = R"(
svg .series{fill:none;stroke-width:2}svg .series.s1{stroke:#2f6db5}svg .series.s2{stroke:#3c9a5f}
svg .series.s3{stroke:#8a4fb0}svg .series.s4{stroke:#b8a02a}svg .series.s5{stroke:#4d5566}
svg .seg.c0{fill:#2f6db5}svg .seg.c1{fill:#d9692b}svg .seg.c2{fill:#3c9a5f}svg .seg.c3{fill:#8a4fb0}
svg .seg.c4{fill:#b8a02a}svg .seg.c5{fill:#c94f7c}svg .seg.c6{fill:#4aa3b5}svg .seg.c7{fill:#7d8a2e}
svg .seg.c8{fill:#a0522d}svg .seg.c9{fill:#6a6fd0}svg .seg.other{fill:#b8bfcc}
span.small{color:#5a6474;font-size:11px}
)";

}  // namespace

std::string profileReportHtml(const std::string& jsonl, const std::string& source) {
  const std::vector<Row> rows = parseRows(jsonl, source);
  const std::vector<std::string> names = systemNames(rows);
  const Row& first = rows.front();
  std::string h =
      "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>cow profile: " +
      escape(first.preset) + "</title><style>";
  h += html::kStyle;
  h += kProfileStyle;
  h += "</style></head><body><main><h1>Throughput profile</h1>";
  h += "<p class=\"note\">Preset " + escape(first.preset) + ", localizer " +
       escape(first.localizer) + ", explorer " + escape(first.explorer) + "; " +
       std::to_string(rows.size()) + " configurations, about " + formatFixed(first.seconds, 1) +
       " s each, on " + escape(first.processor.empty() ? "an unnamed processor" : first.processor) +
       " (" + std::to_string(first.hardware_threads) +
       " hardware threads). A step is one action of one episode. Shares are of each "
       "configuration's measured wall time; the first tick (where the first houses load) is a "
       "warm-up outside every figure but the house counts. trace.json beside this page holds "
       "the first ticks of the largest configuration: open it in ui.perfetto.dev.</p>";
  h += "<div class=\"charts\">" + throughputChart(rows) + sharesChart(rows, names) + "</div>";
  h += "<h2>Configurations</h2>" + configurationsTable(rows);
  h += "<h2>Systems</h2><p class=\"note\">Each system's share of the wall time, then its time "
       "per call (a call a tick) and items per second (pixels, slots: what the system "
       "counts).</p>";
  h += systemsTable(rows, names);
  h += "<h2>Memory per slot</h2><p class=\"note\">The agent table's columns, beyond the houses "
       "every slot shares.</p>";
  h += memoryTable(first);
  return h + "</main></body></html>\n";
}

void writeProfileReport(const fs::path& profile_jsonl, const fs::path& out) {
  const std::string html = profileReportHtml(readFileBytes(profile_jsonl), profile_jsonl.string());
  std::ofstream file(out, std::ios::binary | std::ios::trunc);
  file << html;
  if (!file.flush()) throw Error(out.string(), "cannot be written");
}

}  // namespace cow
