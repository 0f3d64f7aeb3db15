// The profile page from profile.jsonl lines: a polyline per thread count through its batches in
// order, a stacked bar per configuration whose segments add up to the plot's width, and a bad
// line named with its number and field.
#include "io/profile_report.hpp"

#include <gtest/gtest.h>

#include <string>

#include <nlohmann/json.hpp>

#include "engine/error.hpp"
#include "tests/support/text_support.hpp"

namespace cow {
namespace {

std::string line(int threads, int batch, double sps, double render_share, double other_share) {
  nlohmann::json j = {{"threads", threads},
                      {"batch", batch},
                      {"ticks", 10},
                      {"houses_prepared", 0},
                      {"warmup_houses_prepared", 1},
                      {"seconds", 2.0},
                      {"steps_per_s", sps},
                      {"bytes_per_slot", 1351392},
                      {"resident_bytes", 4e8},
                      {"ms_per_house", 700.0},
                      {"house_wait_share", 0.0},
                      {"outside_steps_share", other_share},
                      {"preset", "habitat-like"},
                      {"localizer", "oracle"},
                      {"explorer", "fbe"},
                      {"processor", "Test CPU"},
                      {"hardware_threads", 2},
                      {"columns",
                       {{{"name", "depth"}, {"bytes_per_slot", 200704}},
                        {{"name", "rgb"}, {"bytes_per_slot", 150528}},
                        {{"name", "action"}, {"bytes_per_slot", 4}}}},
                      {"systems",
                       {{{"name", "render"},
                         {"share", render_share},
                         {"items_per_s", 3.7e7},
                         {"ms_per_call", 21.5}},
                        {{"name", "mapping"},
                         {"share", 1 - render_share - other_share},
                         {"items_per_s", 1000.0},
                         {"ms_per_call", 4.0}}}}};
  return j.dump() + "\n";
}

using testing::occurrences;

TEST(ProfileReport, DrawsALinePerThreadCountAndABarPerConfiguration) {
  const std::string jsonl = line(1, 64, 560, 0.75, 0.05) + line(1, 16, 546, 0.7, 0.1) +
                            line(2, 16, 1121, 0.7, 0.1) + line(2, 64, 1090, 0.74, 0.06);
  const std::string page = profileReportHtml(jsonl, "profile.jsonl");
  EXPECT_EQ(occurrences(page, "<polyline"), 2u);
  // Batch 16 before 64 on each line, whatever the order of the file: x grows along it.
  const size_t first = page.find("<polyline points=\"");
  ASSERT_NE(first, std::string::npos);
  const std::string points = page.substr(first + 18, page.find('"', first + 18) - first - 18);
  const double x0 = std::stod(points), x1 = std::stod(points.substr(points.find(' ') + 1));
  EXPECT_LT(x0, x1) << points;
  for (const char* name :
       {"1 thread, batch 16", "2 threads, batch 64", "Test CPU", "37.0 M/s", "render", "mapping",
        "outside the steps", "1 smaller columns", "<th>depth</th><td>200.7</td><td>57.1%</td>"})
    EXPECT_NE(page.find(name), std::string::npos) << name;
  // Each configuration's three segments (render, mapping, outside) plus the legend's three.
  EXPECT_EQ(occurrences(page, "class=\"seg "), 4u * 3 + 3);
}

TEST(ProfileReport, ABadLineIsNamed) {
  std::string broken = line(1, 16, 546, 0.7, 0.1);
  broken.replace(broken.find("\"steps_per_s\""), 13, "\"steps_per_x\"");
  try {
    profileReportHtml(line(1, 8, 100, 0.5, 0.1) + broken, "out/profile.jsonl");
    FAIL() << "accepted a line without steps_per_s";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("out/profile.jsonl: line 2"), std::string::npos) << what;
    EXPECT_NE(what.find("steps_per_s"), std::string::npos) << what;
  }
  EXPECT_THROW(profileReportHtml("", "empty.jsonl"), Error);
  EXPECT_THROW(profileReportHtml("{not json\n", "bad.jsonl"), Error);
}

}  // namespace
}  // namespace cow
