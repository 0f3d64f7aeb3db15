// cow eval's results on generated episodes of both presets, against result lines recorded before
// the run layer was built (tests/data/reference/<preset>.jsonl: 2 val houses, 8 episodes each,
// the default config). A change that moves any number of any episode fails here: if the change
// means to (a fix of the navigator, say), record the lines again and say why in its log.
// habitat-like's were recorded again when the preset turned RGB and depth noise on, and both
// when the lines gained the trajectory error (every other field as it was).
#include <algorithm>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;

std::vector<std::string> sortedLines(const std::string& text) {
  std::istringstream in(text);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::sort(lines.begin(), lines.end());
  return lines;
}

class ReferenceResultsTest : public cow::testing::CliTest,
                             public ::testing::WithParamInterface<std::string> {};

TEST_P(ReferenceResultsTest, DefaultConfigGivesTheRecordedResults) {
  const std::string preset = GetParam();
  const fs::path houses = dir_ / "houses", episodes = dir_ / "episodes.json.gz";
  ASSERT_EQ(cow("scenes gen --preset " + preset + " --split val --count 2 --out " + houses.string())
                .exit_code,
            0);
  const Result gen = cow("episodes gen --preset " + preset + " --split val --houses " +
                         houses.string() + " --per-house 8 --out " + episodes.string());
  ASSERT_EQ(gen.exit_code, 0) << gen.err;
  const Result run =
      cow("eval --preset " + preset + " --episodes " + episodes.string() + " --houses " +
          houses.string() + " --batch 8 --no-report --out " + (dir_ / "run").string());
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const std::vector<std::string> got = sortedLines(readFile(dir_ / "run" / "episodes.jsonl"));
  const std::vector<std::string> recorded =
      sortedLines(readFile(fs::path(COW_REFERENCE_DIR) / (preset + ".jsonl")));
  ASSERT_EQ(recorded.size(), 16u);
  ASSERT_EQ(got.size(), recorded.size());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], recorded[i]) << "line " << i;
}

INSTANTIATE_TEST_SUITE_P(BothPresets, ReferenceResultsTest,
                         ::testing::Values("habitat-like", "robothor-like"), [](const auto& info) {
                           std::string name = info.param;
                           name.erase(std::remove(name.begin(), name.end(), '-'), name.end());
                           return name;
                         });

}  // namespace
