// cow report end to end: a real run's page holds every number of its summary.json as summary.md
// formats it, draws its charts as inline SVG, fetches nothing, pairs runs of the two presets into
// the Figure 5 scatter, and renders in a real (headless) browser.
#include <charconv>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/support/chromium_support.hpp"
#include "tests/support/text_support.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;
using Json = nlohmann::json;

std::string fixed(double v, int decimals) {
  char buf[64];
  auto [end, ec] = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, decimals);
  return std::string(buf, end);
}
std::string percent(const Json& fraction) { return fixed(100.0 * fraction.get<double>(), 1); }
std::string cell(const std::string& text) { return "<td>" + text + "</td>"; }

// The table rows the page must hold, built from summary.json alone.
std::vector<std::string> expectedRows(const Json& summary) {
  std::vector<std::string> rows;
  for (const char* mean : {"overall", "class_balanced"}) {
    const Json& m = summary.at(mean);
    rows.push_back(
        std::string("<th scope=\"row\">") +
        (std::string(mean) == "overall" ? "overall" : "class-balanced") + "</th>" +
        cell(std::to_string(m.at("episodes").get<int64_t>())) + cell(percent(m.at("success"))) +
        cell(percent(m.at("spl"))) + cell(percent(m.at("soft_spl"))) +
        cell(fixed(m.at("distance_to_goal").get<double>(), 2)) +
        cell(percent(m.at("success_cow"))) + cell(percent(m.at("success_habitat"))) +
        cell(fixed(m.at("steps").get<double>(), 1)) + cell(percent(m.at("action_success_rate"))) +
        cell(fixed(m.at("ate").get<double>(), 3)));
  }
  for (const Json& c : summary.at("categories")) {
    std::string row = "<th scope=\"row\">" + c.at("category").get<std::string>() + "</th>" +
                      cell(std::to_string(c.at("episodes").get<int64_t>()));
    if (c.at("success").is_null())
      row += "<td>-</td><td>-</td><td>-</td><td>-</td><td>-</td><td>-</td>";
    else
      row +=
          cell(percent(c.at("success"))) + cell(percent(c.at("spl"))) +
          cell(percent(c.at("soft_spl"))) + cell(fixed(c.at("distance_to_goal").get<double>(), 2)) +
          cell(fixed(c.at("steps").get<double>(), 1)) + cell(percent(c.at("action_success_rate")));
    row += cell(std::to_string(c.at("unreachable").get<int64_t>()));
    rows.push_back(row);
  }
  for (const auto& [name, count] : summary.at("failures").items())
    rows.push_back("<th scope=\"row\">" + name + "</th>" +
                   cell(std::to_string(count.get<int64_t>())));
  return rows;
}

using cow::testing::occurrences;

class ReportTest : public cow::testing::SmallDatasetTest {
 protected:
  void SetUp() override {
    SmallDatasetTest::SetUp();
    if (HasFatalFailure()) return;
    const Result eval = cow("eval --preset robothor-like --episodes " + dataset().string() +
                            " --out " + run().string());
    ASSERT_EQ(eval.exit_code, 0) << eval.err;
    summary_ = Json::parse(readFile(run() / "summary.json"));
  }
  fs::path run() const { return dir_ / "run"; }

  Json summary_;
};

TEST_F(ReportTest, PageHoldsTheSummaryAndItsCharts) {
  const fs::path page = dir_ / "report.html";
  const Result r = cow("report " + run().string() + " --out " + page.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = readFile(page);
  ASSERT_FALSE(html.empty());

  EXPECT_GE(summary_.at("categories").size(), 2u);
  for (const std::string& row : expectedRows(summary_))
    EXPECT_NE(html.find(row), std::string::npos) << row;
  // The overall and class-balanced rows appear in the comparison and in the run's section.
  EXPECT_EQ(occurrences(html, expectedRows(summary_)[0]), 2u);

  // Category bars (SPL, Success), two histograms, the outcomes: five charts, drawn in SVG; then
  // the paths and the position error of each of the 3 episodes whose trajectories the run
  // recorded (dead reckoning: no corrected path, no slam map).
  EXPECT_EQ(occurrences(html, "<svg class=\"chart\""), 5u + 2 * 3);
  EXPECT_EQ(occurrences(html, "</svg>"), 5u + 2 * 3);
  EXPECT_EQ(occurrences(html, "<h3>Odometry and drift</h3>"), 1u);
  EXPECT_EQ(occurrences(html, "class=\"path-dead-reckoned\""), 2u * 3);
  EXPECT_EQ(occurrences(html, "class=\"path-corrected\""), 0u);
  EXPECT_EQ(occurrences(html, "<img class=\"map\""), 0u);
  EXPECT_GE(occurrences(html, "<rect "), summary_.at("categories").size() * 2);
  EXPECT_NE(html.find("SPL per category"), std::string::npos);
  EXPECT_NE(html.find("Distance to goal at failure"), std::string::npos);
  // The configuration table.
  EXPECT_NE(html.find("<th>preset</th><td>robothor-like</td>"), std::string::npos);
  EXPECT_NE(html.find("<th>localizer</th><td>oracle</td>"), std::string::npos);
  EXPECT_NE(html.find("<th>max steps</th><td>500</td>"), std::string::npos);
  // One run cannot be paired across presets: the page says so instead of an empty chart.
  EXPECT_NE(html.find("No pair of runs to compare"), std::string::npos);

  // Self-contained: no script, nothing fetched from anywhere.
  EXPECT_EQ(html.find("<script"), std::string::npos);
  for (const char* link :
       {"src=\"http", "href=\"http", "src='http", "href='http", "url(http", "@import"})
    EXPECT_EQ(html.find(link), std::string::npos) << link;
  EXPECT_EQ(html.find("http"), std::string::npos);
}

TEST_F(ReportTest, FailureAnalysisCountsEachReasonAndLinksItsFirstVideos) {
  // The run with its result lines rewritten: six step limits, two stops far away, the rest
  // successes, and a video for the second step limit only.
  const fs::path edited = dir_ / "edited";
  fs::copy(run(), edited, fs::copy_options::recursive);
  std::vector<Json> lines;
  {
    std::ifstream in(edited / "episodes.jsonl");
    for (std::string line; std::getline(in, line);) lines.push_back(Json::parse(line));
  }
  ASSERT_GE(lines.size(), 8u);
  for (size_t i = 0; i < lines.size(); ++i) {
    Json& l = lines[i];
    l["failure_reason"] = i < 6 ? "step_limit" : i < 8 ? "stopped_far" : "";
    l["goal_frontiers"] = i < 3 ? 2 : 0;
    l["map_resets"] = i < 6 && i % 2 == 0 ? 1 : 0;
    if (i < 6) {
      l["steps"] = 500;
      l["distance_to_goal"] = 2.0 + static_cast<double>(i);  // 2..7: median 4.50
    } else if (i < 8) {
      l["steps"] = i == 6 ? 40 : 60;               // median 50
      l["distance_to_goal"] = i == 6 ? 3.0 : 1.5;  // median 2.25
    }
  }
  {
    std::ofstream out(edited / "episodes.jsonl", std::ios::trunc);
    for (const Json& l : lines) out << l.dump() << "\n";
  }
  fs::remove_all(edited / "videos");
  fs::create_directories(edited / "videos");
  const std::string video =
      "episode_" + std::to_string(lines[1].at("index").get<int64_t>()) + ".mp4";
  std::ofstream(edited / "videos" / video) << "not a real video";

  const fs::path page = dir_ / "failures.html";
  const Result r = cow("report " + edited.string() + " --out " + page.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = readFile(page);
  const std::string n = std::to_string(lines.size());
  EXPECT_NE(html.find("<th scope=\"row\">edited</th><td class=\"text\">robothor-like</td><td>" + n +
                      "</td><td>" + std::to_string(lines.size() - 8) +
                      "</td><td>6</td><td>2</td><td>0</td><td>0</td><td>0</td>"),
            std::string::npos);
  const auto id = [&](size_t i) { return lines[i].at("episode_id").get<std::string>(); };
  const double total = static_cast<double>(lines.size());
  EXPECT_NE(html.find("<th scope=\"row\">step_limit</th><td>6</td><td>" + percent(6 / total) +
                      "</td><td>4.50</td><td>500</td><td>3</td><td>3</td><td class=\"text\">" +
                      id(0) + ", <a href=\"edited/videos/" + video + "\">" + id(1) + "</a>, " +
                      id(2) + ", " + id(3) + ", ...</td>"),
            std::string::npos)
      << html.substr(html.find("Failure analysis"), 1500);
  EXPECT_NE(html.find("<th scope=\"row\">stopped_far</th><td>2</td><td>" + percent(2 / total) +
                      "</td><td>2.25</td><td>50</td><td>0</td><td>0</td><td class=\"text\">" +
                      id(6) + ", " + id(7) + "</td>"),
            std::string::npos);
  // Reasons no episode failed by get no row there.
  const size_t section = html.find("<h3>Failure analysis</h3>");
  ASSERT_NE(section, std::string::npos);
  EXPECT_EQ(html.find("<th scope=\"row\">stopped_not_visible</th>", section), std::string::npos);
}

TEST_F(ReportTest, PairsPresetsIntoFigure5AndLinksVideos) {
  // The same run relabelled as habitat-like stands in for a run of the other preset.
  const fs::path habitat = dir_ / "habitat";
  fs::copy(run(), habitat, fs::copy_options::recursive);
  Json config = Json::parse(readFile(habitat / "config.json"));
  config["preset"] = "habitat-like";
  std::ofstream(habitat / "config.json") << config.dump(2);

  const fs::path videos = run() / "videos";
  fs::create_directories(videos);
  std::ofstream(videos / "episode_0.mp4") << "not really a video";
  std::ofstream(videos / "episode_1.mp4") << "not really a video";
  cv::Mat thumb(16, 16, CV_8UC3, cv::Scalar(40, 160, 220));
  ASSERT_TRUE(cv::imwrite((videos / "episode_0.png").string(), thumb));

  // The same pair again as a learned explorer's, and a random explorer's run with no partner.
  auto relabel = [&](const fs::path& from, const std::string& name, const std::string& explorer) {
    const fs::path to = dir_ / name;
    fs::copy(from, to, fs::copy_options::recursive);
    Json c = Json::parse(readFile(to / "config.json"));
    c["explorer"] = explorer;
    std::ofstream(to / "config.json") << c.dump(2);
    return to;
  };
  const fs::path learned_habitat =
      relabel(habitat, "learned-habitat", "learned:data/explorers/hab-learn.safetensors");
  const fs::path learned_robothor =
      relabel(run(), "learned-robothor", "learned:runs/hab-learn/explorer.safetensors");
  const fs::path random_robothor = relabel(run(), "random-robothor", "random");

  const fs::path page = dir_ / "both.html";
  const Result r = cow("report " + habitat.string() + " " + run().string() + " " +
                       learned_habitat.string() + " " + learned_robothor.string() + " " +
                       random_robothor.string() + " --out " + page.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = readFile(page);
  EXPECT_EQ(html.find("No pair of runs to compare"), std::string::npos);
  EXPECT_NE(html.find("SPL, habitat-like vs robothor-like"), std::string::npos);
  // A point per (localizer, prompts, explorer) with both presets, coloured by explorer.
  EXPECT_EQ(occurrences(html, "<circle "), 2u);
  EXPECT_EQ(occurrences(html, "class=\"point s0\"><title>oracle / openai / FBE: "), 1u);
  EXPECT_EQ(occurrences(html, "class=\"point s1\"><title>oracle / openai / hab-learn: "), 1u);
  EXPECT_EQ(html.find("/ random"), std::string::npos);
  EXPECT_NE(html.find("<td class=\"text\" rowspan=\"2\">hab-learn</td>"), std::string::npos);
  // One row pair per run in the comparison, then each run's own section.
  EXPECT_EQ(occurrences(html, expectedRows(summary_)[0]), 10u);
  EXPECT_EQ(occurrences(html, "<section class=\"run\">"), 5u);
  // Videos are linked relative to the page; a PNG next to one is its inlined thumbnail.
  EXPECT_NE(html.find("<a href=\"run/videos/episode_0.mp4\"><img alt=\"episode_0.mp4\" "
                      "src=\"data:image/png;base64,iVBORw0KGgo"),
            std::string::npos);
  EXPECT_NE(html.find("<a href=\"run/videos/episode_1.mp4\">episode_1.mp4</a>"), std::string::npos);
}

TEST_F(ReportTest, BadInputIsOneClearLine) {
  const fs::path missing = dir_ / "no_such_run";
  Result r = cow("report " + missing.string() + " --out " + (dir_ / "a.html").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(missing.string()), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;

  std::ofstream(run() / "summary.json") << "{\"headline_success\": \"cow\", \"episodes\": ";
  r = cow("report " + run().string() + " --out " + (dir_ / "b.html").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find((run() / "summary.json").string()), std::string::npos) << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;

  // Well-formed JSON that is not a summary.
  std::ofstream(run() / "summary.json") << "{\"episodes\": 3}";
  r = cow("report " + run().string() + " --out " + (dir_ / "c.html").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find((run() / "summary.json").string() + ": field headline_success: missing"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "c.html"));

  // A real summary with one value of the wrong type: the field is named by its path.
  Json broken = summary_;
  broken["categories"][0]["unreachable"] = "none";
  std::ofstream(run() / "summary.json") << broken.dump();
  r = cow("report " + run().string() + " --out " + (dir_ / "d.html").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("summary.json: field categories[0].unreachable: expected an integer"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(lineCount(r.err), 1) << r.err;
}

// The page as a browser sees it: headless Chromium's DOM holds the summary values, and its
// screenshot (kept in the build tree) is a real picture.
TEST_F(ReportTest, RendersInHeadlessChromium) {
  ASSERT_TRUE(cow::testing::chromiumInstalled()) << cow::testing::kNoChromium;
  const fs::path page = dir_ / "report.html";
  ASSERT_EQ(cow("report " + run().string() + " --out " + page.string()).exit_code, 0);

  const fs::path artifacts = COW_TEST_ARTIFACTS;
  fs::create_directories(artifacts);
  const fs::path screenshot = artifacts / "report_screenshot.png";
  fs::remove(screenshot);
  const fs::path dom = dir_ / "dom.html";
  const std::string dump = cow::testing::headlessChromium(dir_ / "profile-dom") +
                           " --dump-dom file://" + page.string() + " >" + dom.string() + " 2>" +
                           (dir_ / "chromium-dom.err").string();
  ASSERT_EQ(std::system(dump.c_str()), 0) << readFile(dir_ / "chromium-dom.err");
  const std::string text = readFile(dom);
  ASSERT_NE(text.find("ObjectNav evaluation report"), std::string::npos) << text.substr(0, 500);
  for (const std::string& row : expectedRows(summary_))
    EXPECT_NE(text.find(row), std::string::npos) << row;
  EXPECT_EQ(occurrences(text, "<svg class=\"chart\""), 5u + 2 * 3);  // as above: 3 trajectories

  const std::string shot = cow::testing::headlessChromium(dir_ / "profile-shot") +
                           " --screenshot=" + screenshot.string() +
                           " --hide-scrollbars --window-size=1280,2000 file://" + page.string() +
                           " >" + (dir_ / "chromium-shot.err").string() + " 2>&1";
  ASSERT_EQ(std::system(shot.c_str()), 0) << readFile(dir_ / "chromium-shot.err");
  ASSERT_TRUE(fs::exists(screenshot)) << readFile(dir_ / "chromium-shot.err");
  EXPECT_GT(fs::file_size(screenshot), 20000u);
  const cv::Mat png = cv::imread(screenshot.string());
  ASSERT_FALSE(png.empty());
  EXPECT_EQ(png.cols, 1280);
  EXPECT_EQ(png.rows, 2000);
  // Text, tables and charts, not a blank page.
  cv::Scalar mean, stddev;
  cv::meanStdDev(png, mean, stddev);
  EXPECT_GT(stddev[0], 10.0);
}

}  // namespace
