// Drift end to end: a slam run's trajectory files agree with its result lines' ATE (recomputed
// from the recorded paths), its maps with and without correction are written and shown in the
// report; cow eval --sweep runs every combination as a run of its own, with the results a
// single run of that combination gives, and refuses a bad value before anything runs.
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;
using Json = nlohmann::json;

class DriftTest : public cow::testing::SmallDatasetTest {
 protected:
  Result eval(const fs::path& out, const std::string& extra) {
    return cow("eval --preset robothor-like --episodes " + dataset().string() + " --out " +
               out.string() + " --batch 4 " + extra);
  }
};

// The result lines by episode index.
std::map<int64_t, Json> resultsByIndex(const fs::path& run) {
  std::map<int64_t, Json> results;
  std::istringstream in(readFile(run / "episodes.jsonl"));
  for (std::string line; std::getline(in, line);) {
    Json j = Json::parse(line);
    const auto index = j.at("index").get<int64_t>();
    results[index] = std::move(j);
  }
  return results;
}

double rmse(const Json& a, const Json& b) {
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    const double dx = a[i][0].get<double>() - b[i][0].get<double>();
    const double dz = a[i][1].get<double>() - b[i][1].get<double>();
    sum += dx * dx + dz * dz;
  }
  return std::sqrt(sum / static_cast<double>(a.size()));
}

TEST_F(DriftTest, SlamRunRecordsPathsWhoseErrorIsTheResultsAte) {
  const fs::path run = dir_ / "slam";
  const Result r = eval(run, "--set odometry=slam --set actuation_noise_scale=2 --trajectories 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::map<int64_t, Json> results = resultsByIndex(run);
  ASSERT_EQ(results.size(), 10u);
  const fs::path dir = run / "trajectories";
  EXPECT_FALSE(fs::exists(dir / "episode_2.json")) << "only the first 2 are recorded";
  double dead_reckoning_error = 0, slam_error = 0;
  for (int64_t index : {0, 1}) {
    const std::string name = "episode_" + std::to_string(index);
    const Json t = Json::parse(readFile(dir / (name + ".json")));
    const Json& result = results.at(index);
    EXPECT_EQ(t.at("episode_id"), result.at("episode_id"));
    EXPECT_EQ(t.at("odometry"), "slam");
    // One point per step: the instants the actions were chosen at, which the ATE is over.
    const auto steps = result.at("steps").get<size_t>();
    ASSERT_EQ(t.at("true").size(), steps);
    ASSERT_EQ(t.at("estimated").size(), steps);
    ASSERT_EQ(t.at("dead_reckoned").size(), steps);
    EXPECT_EQ(t.at("ate").get<double>(), result.at("ate").get<double>());
    // Recomputed from the paths (positions to 0.1 mm): the metric measures what it says.
    EXPECT_NEAR(rmse(t.at("true"), t.at("estimated")), result.at("ate").get<double>(), 2e-4)
        << name;
    dead_reckoning_error += rmse(t.at("true"), t.at("dead_reckoned"));
    slam_error += rmse(t.at("true"), t.at("estimated"));
    // Both maps side by side, each square, under their labels.
    const cv::Mat map = cv::imread((dir / (name + "_map.png")).string());
    ASSERT_FALSE(map.empty()) << name;
    EXPECT_GT(map.cols, 2 * (map.rows - 30)) << map.cols << " x " << map.rows;
  }
  EXPECT_GT(dead_reckoning_error, 0.0) << "2x actuation noise moves dead reckoning off";
  EXPECT_LT(slam_error, dead_reckoning_error);

  // Recording only reads the world: the same results without it.
  const fs::path unrecorded = dir_ / "unrecorded";
  ASSERT_EQ(eval(unrecorded, "--set odometry=slam --set actuation_noise_scale=2 --trajectories 0")
                .exit_code,
            0);
  EXPECT_FALSE(fs::exists(unrecorded / "trajectories"));
  EXPECT_EQ(cow::testing::sortedResultLines(unrecorded / "episodes.jsonl"),
            cow::testing::sortedResultLines(run / "episodes.jsonl"));

  const std::string report = readFile(run / "report.html");
  EXPECT_NE(report.find("<h3>Odometry and drift</h3>"), std::string::npos);
  EXPECT_NE(report.find("class=\"path-corrected\""), std::string::npos);
  EXPECT_NE(report.find("<img class=\"map\" alt=\"episode_1_map.png\""), std::string::npos);

  // The true pose: nothing drifts, nothing is recorded, every ATE is 0.
  const fs::path exact = dir_ / "true-pose";
  ASSERT_EQ(eval(exact, "--set odometry=true-pose").exit_code, 0);
  EXPECT_FALSE(fs::exists(exact / "trajectories"));
  for (const auto& [index, result] : resultsByIndex(exact))
    EXPECT_EQ(result.at("ate").get<double>(), 0.0) << index;
  EXPECT_EQ(readFile(exact / "report.html").find("Odometry and drift"), std::string::npos);
}

TEST_F(DriftTest, SweepRunsEveryCombinationAsItsOwnRun) {
  const fs::path out = dir_ / "sweep";
  const std::string sweep =
      "--limit 4 --sweep odometry=dead-reckoning,slam --sweep actuation_noise_scale=1,2 ";
  const Result r = eval(out, sweep);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<std::string> names = {"odometry=dead-reckoning,actuation_noise_scale=1",
                                          "odometry=dead-reckoning,actuation_noise_scale=2",
                                          "odometry=slam,actuation_noise_scale=1",
                                          "odometry=slam,actuation_noise_scale=2"};
  const std::string md = readFile(out / "sweep.md");
  size_t last = 0;
  for (const std::string& name : names) {
    ASSERT_TRUE(fs::exists(out / name / "episodes.jsonl")) << name;
    EXPECT_EQ(resultsByIndex(out / name).size(), 4u) << name;
    const size_t row = md.find("| " + name + " | 4 |");
    ASSERT_NE(row, std::string::npos) << md;
    EXPECT_GT(row, last) << "rows in sweep order";
    last = row;
  }
  EXPECT_NE(r.out.find(md), std::string::npos) << "the table is printed too";
  const std::string report = readFile(out / "report.html");
  for (const std::string& name : names)
    EXPECT_NE(report.find("<h2>" + name + "</h2>"), std::string::npos) << name;

  // A combination gives what a run of it alone gives.
  const fs::path alone = dir_ / "alone";
  ASSERT_EQ(eval(alone, "--limit 4 --set odometry=slam --set actuation_noise_scale=2").exit_code,
            0);
  EXPECT_EQ(cow::testing::sortedResultLines(alone / "episodes.jsonl"),
            cow::testing::sortedResultLines(out / names[3] / "episodes.jsonl"));

  // Again with --resume: every run is complete, nothing changes.
  const std::string before = readFile(out / names[2] / "episodes.jsonl");
  ASSERT_EQ(eval(out, sweep + "--resume").exit_code, 0);
  EXPECT_EQ(readFile(out / names[2] / "episodes.jsonl"), before);
}

TEST_F(DriftTest, BadSweepIsOneLineBeforeAnythingRuns) {
  for (const std::string& bad :
       {std::string("odometry=slam,warp"), std::string("odometry="), std::string("=1"),
        std::string("odometry=slam,slam"), std::string("no_such_key=1")}) {
    const fs::path out = dir_ / "bad";
    const Result r = eval(out, "--sweep actuation_noise_scale=1,2 --sweep " + bad);
    EXPECT_EQ(r.exit_code, 2) << bad << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out / "actuation_noise_scale=1")) << bad << ": nothing ran";
  }
}

}  // namespace
