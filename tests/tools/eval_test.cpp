// cow eval end to end on a small generated dataset: the results do not depend on threads or
// batch size, a run killed with SIGKILL resumes to the same results, and bad input is one clear
// line with exit code 2.
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <zlib.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "run/benchmark.hpp"
#include "scenes/catalog.hpp"
#include "scenes/episodes.hpp"
#include "scenes/house.hpp"
#include "scenes/model_cache.hpp"
#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;

class EvalTest : public cow::testing::SmallDatasetTest {
 protected:
  Result eval(const std::string& run, const std::string& extra) {
    return cow("eval --preset robothor-like --episodes " + dataset().string() + " --out " +
               (dir_ / run).string() + " " + extra);
  }
  // The run's result lines sorted by episode id (they are written in finishing order).
  std::vector<std::string> sortedResults(const std::string& run) {
    return cow::testing::sortedResultLines(dir_ / run / "episodes.jsonl");
  }
};

TEST_F(EvalTest, ResultsDoNotDependOnThreadsOrBatch) {
  const Result one = eval("one", "--threads 1 --batch 1");
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Result many = eval("many", "--threads 2 --batch 64");
  ASSERT_EQ(many.exit_code, 0) << many.err;
  const std::vector<std::string> a = sortedResults("one"), b = sortedResults("many");
  ASSERT_EQ(a.size(), 10u);
  EXPECT_EQ(a, b);
  // The summary is computed from the same set of results.
  EXPECT_EQ(readFile(dir_ / "one" / "summary.json"), readFile(dir_ / "many" / "summary.json"));
  // The oracle navigator finds most goals in these small apartments.
  EXPECT_NE(one.out.find("| overall | 10 |"), std::string::npos) << one.out;
  for (const char* file : {"config.json", "summary.md", "report.html"})
    EXPECT_TRUE(fs::exists(dir_ / "one" / file)) << file;
}

TEST_F(EvalTest, KilledRunResumesToTheSameResults) {
  ASSERT_EQ(eval("whole", "--batch 2").exit_code, 0);
  const std::vector<std::string> whole = sortedResults("whole");
  ASSERT_EQ(whole.size(), 10u);

  // Start the same run in the background and kill it once a few episodes are written.
  const fs::path run = dir_ / "killed";
  const std::string command =
      cowCommand("eval --preset robothor-like --episodes " + dataset().string() + " --out " +
                 run.string() + " --batch 2 --threads 1") +
      " >/dev/null 2>&1 & echo $! > " + (dir_ / "pid").string();
  ASSERT_EQ(std::system(command.c_str()), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const pid_t pid = static_cast<pid_t>(std::stol(readFile(dir_ / "pid")));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  size_t written = 0;
  while (std::chrono::steady_clock::now() < deadline) {
    const std::string log = readFile(run / "episodes.jsonl");
    written = static_cast<size_t>(std::count(log.begin(), log.end(), '\n'));
    if (written >= 3) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_GE(written, 3u);
  const size_t before = sortedResults("killed").size();
  EXPECT_LT(before, 10u) << "the run finished before it could be killed";

  // Without --resume the run refuses to touch the results already written.
  const Result refused = eval("killed", "--batch 2");
  EXPECT_EQ(refused.exit_code, 2);
  EXPECT_NE(refused.err.find("--resume"), std::string::npos) << refused.err;

  const Result resumed = eval("killed", "--batch 2 --resume");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_EQ(sortedResults("killed"), whole);
}

// SIGINT or SIGTERM: the run stops filling slots, drops the episodes in flight, writes the summary
// of those done marked interrupted, and exits 130 or 143; no video is left half written, and
// --resume finishes with the results of an uninterrupted run.
TEST_F(EvalTest, ASignalStopsTheRunWithTheSummaryOfWhatIsDone) {
  ASSERT_EQ(eval("whole", "--batch 2 --threads 1 --no-report").exit_code, 0);
  const std::vector<std::string> whole = sortedResults("whole");
  for (const int signal : {SIGINT, SIGTERM}) {
    const std::string name = "signalled_" + std::to_string(signal);
    const fs::path run = dir_ / name;
    const pid_t pid = start(cowCommand("eval --preset robothor-like --episodes " +
                                       dataset().string() + " --out " + run.string() +
                                       " --batch 2 --threads 1 --video 10 --no-report"));
    ASSERT_GE(pid, 0);
    waitForResults(run, 3);
    ASSERT_EQ(::kill(pid, signal), 0);
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status)) << "ended by the signal itself";
    EXPECT_EQ(WEXITSTATUS(status), 128 + signal);
    const std::string err = readFile(dir_ / "err.txt");
    EXPECT_NE(err.find("--resume goes on"), std::string::npos) << err;

    const size_t done = sortedResults(name).size();
    ASSERT_GE(done, 3u);
    ASSERT_LT(done, 10u) << "the run finished before the signal";
    const std::string summary = readFile(run / "summary.json");
    EXPECT_NE(summary.find("\"interrupted\": true"), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"planned\": 10"), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"episodes\": " + std::to_string(done) + ","), std::string::npos);
    EXPECT_NE(readFile(run / "summary.md").find("**Interrupted** after"), std::string::npos);
    // Videos: one complete file for each episode done, nothing under a temporary name.
    size_t videos = 0;
    for (const fs::directory_entry& e : fs::directory_iterator(run / "videos")) {
      EXPECT_NE(e.path().extension(), ".part") << e.path();
      videos += e.path().extension() == ".mp4";
    }
    EXPECT_EQ(videos, done);
    EXPECT_EQ(readFile(run / ".lock"), "");

    const Result resumed = eval(name, "--batch 2 --resume --no-report");
    ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
    EXPECT_EQ(sortedResults(name), whole);
    EXPECT_EQ(readFile(run / "summary.json").find("interrupted"), std::string::npos);
  }
}

TEST_F(EvalTest, BadInputIsOneClearLine) {
  // Episodes of RoboTHOR categories run with the Habitat preset: unknown goal category.
  Result r = cow("eval --preset habitat-like --episodes " + dataset().string() + " --out " +
                 (dir_ / "wrong_preset").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown goal category"), std::string::npos) << r.err;

  // The houses the episodes name are not where --houses says.
  const fs::path empty = dir_ / "no_houses";
  fs::create_directories(empty);
  r = eval("missing_house", "--houses " + empty.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(empty.string()), std::string::npos) << r.err;

  // A malformed dataset.
  const fs::path broken = dir_ / "broken.json";
  std::ofstream(broken) << "{\"episodes\": [ {\"episode_id\": 0, \"scene_id\": ";
  r = cow("eval --preset robothor-like --episodes " + broken.string() + " --out " +
          (dir_ / "broken_run").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(broken.string()), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

  // An unknown localizer.
  r = eval("bogus", "--localizer clip-bogus");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--localizer: unknown CLIP localizer 'clip-bogus'"), std::string::npos)
      << r.err;

  // An explorer that does not exist, and a config value that is not available yet.
  r = eval("no_explorer", "--explorer walk");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("unknown value 'walk' (known: fbe, random, python, learned:FILE)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "no_explorer"));
  // python is cow.evaluate's explorer: a Python function, which the command has none of.
  r = eval("python_explorer", "--explorer python");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--explorer: python is the explorer of cow.evaluate"), std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "python_explorer"));
  r = eval("noisy", "--set sensor_noise.depth_min_m=20");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("sensor_noise: depth_min_m (20) must be below depth_max_m (10)"),
            std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "noisy"));

  // A CLIP localizer with no weights in the cache says how to get them, before writing anything.
  r = cow("eval --preset robothor-like --episodes " + dataset().string() + " --out " +
              (dir_ / "no_weights").string() + " --localizer clip-gradcam",
          "COW_CACHE=" + (dir_ / "empty_cache").string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--clip-weights: no CLIP weights at"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("tools/get-clip-weights"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "no_weights"));

  // Weights that are not a CLIP checkpoint.
  r = eval("not_clip", "--localizer clip-lang --clip-weights " + broken.string());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(broken.string()), std::string::npos) << r.err;

  // Counts out of range, once accepted (--limit 0 ran everything, --max-steps 0 ran no step).
  const std::pair<const char*, const char*> flags[] = {
      {"--limit 0", "--limit: must be at least 1"},
      {"--limit -5", "--limit: must be at least 1"},
      {"--max-steps 0", "--max-steps: must be between 1 and 10000000, got 0"},
      {"--max-steps -3", "--max-steps: must be between 1 and 10000000, got -3"},
      {"--batch 0", "--batch: must be between 1 and 1048576, got 0"},
      {"--threads -1", "--threads: must be between 0 and 4096, got -1"}};
  for (const auto& [flag, message] : flags) {
    r = eval("bad_flag", flag);
    EXPECT_EQ(r.exit_code, 2) << flag;
    EXPECT_NE(r.err.find(message), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir_ / "bad_flag")) << flag;
  }
}

// --resume continues only the run it finds: the same config (threads and batch may differ) and
// the same episodes and houses; --limit counts only its episodes.
TEST_F(EvalTest, ResumeRefusesAnotherConfigOrDataset) {
  ASSERT_EQ(eval("run", "--limit 4 --no-report").exit_code, 0);
  const std::string results = readFile(dir_ / "run" / "episodes.jsonl");
  const std::string config = readFile(dir_ / "run" / "config.json");

  Result r = eval("run", "--limit 6 --resume --max-steps 300");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("config.json: --resume with another config (max_steps 500 -> 300)"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  r = eval("run", "--limit 6 --resume --set agent.radius_m=0.2");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("agent.radius_m 0.18 -> 0.2"), std::string::npos) << r.err;

  // The same episodes with one byte more: another dataset as far as the run can tell.
  const fs::path other = dir_ / "other.json.gz";
  fs::copy_file(dataset(), other);
  std::ofstream(other, std::ios::app) << " ";
  r = cow("eval --preset robothor-like --episodes " + other.string() + " --houses " +
          houses().string() + " --out " + (dir_ / "run").string() + " --limit 6 --resume");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("run.json: --resume with other episodes or houses"), std::string::npos)
      << r.err;
  EXPECT_EQ(readFile(dir_ / "run" / "episodes.jsonl"), results) << "nothing was added";
  EXPECT_EQ(readFile(dir_ / "run" / "config.json"), config) << "nor overwritten";

  // Threads and batch change no result: the run goes on.
  r = eval("run", "--limit 6 --resume --threads 1 --batch 2 --no-report");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(sortedResults("run").size(), 6u);
  // A smaller --limit summarizes only its own episodes; the others stay recorded.
  r = eval("run", "--limit 3 --resume --no-report");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(readFile(dir_ / "run" / "summary.json").find("\"episodes\": 3,"), std::string::npos);
  EXPECT_EQ(sortedResults("run").size(), 6u);
}

// A dataset's own episode ids (habitat-lab's are any strings) are what the results carry and
// what --video-ids selects; a result line whose id is not the dataset's at its index is refused
// on --resume.
TEST_F(EvalTest, ResultsCarryTheDatasetsOwnEpisodeIds) {
  const fs::path renamed = dir_ / "renamed.json";
  ASSERT_EQ(cow("episodes gen --preset robothor-like --split val --houses " + houses().string() +
                " --per-house 2 --out " + renamed.string())
                .exit_code,
            0);
  nlohmann::json dataset = nlohmann::json::parse(readFile(renamed));
  for (size_t i = 0; i < dataset["episodes"].size(); ++i)
    dataset["episodes"][i]["episode_id"] = "val/ep \"" + std::to_string(100 - i) + "\"";
  std::ofstream(renamed) << dataset.dump();
  const auto run = [&](const std::string& extra) {
    return cow("eval --preset robothor-like --episodes " + renamed.string() + " --houses " +
               houses().string() + " --out " + (dir_ / "ids").string() + " --no-report " + extra);
  };
  Result r = run("--limit 3 --video-ids 'val/ep \"99\"'");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::vector<std::string> lines = sortedResults("ids");
  ASSERT_EQ(lines.size(), 3u);
  for (size_t i = 0; i < lines.size(); ++i) {
    const nlohmann::json line = nlohmann::json::parse(lines[i]);
    EXPECT_EQ(line["episode_id"], "val/ep \"" + std::to_string(100 - i) + "\"") << lines[i];
    EXPECT_EQ(line["index"], i) << lines[i];
  }
  EXPECT_TRUE(fs::exists(dir_ / "ids" / "videos" / "episode_1.mp4"));  // named by index
  EXPECT_FALSE(fs::exists(dir_ / "ids" / "videos" / "episode_0.mp4"));

  r = run("--limit 3 --video-ids 7");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--video-ids: no episode '7' among the run's 3 episodes"), std::string::npos)
      << r.err;

  // An edited result line: its id is not the one the dataset has at its index.
  std::string results = readFile(dir_ / "ids" / "episodes.jsonl");
  results.replace(results.find("ep \\\"98\\\""), 9, "ep \\\"12\\\"");
  std::ofstream(dir_ / "ids" / "episodes.jsonl") << results;
  r = run("--limit 4 --resume");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("episodes.jsonl: the result of index 2 is episode 'val/ep \"12\"', the "
                       "dataset's is 'val/ep \"98\"'"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

// One process writes a run folder: a second is refused while the first holds the lock, and a
// lock left by a process that died is taken over.
TEST_F(EvalTest, OneProcessPerRunFolder) {
  const fs::path run = dir_ / "locked";
  {
    // A live holder: this test process, as another cow eval would be.
    const int fd = holdRunLock(run, "pid 4242 on elsewhere\n");
    ASSERT_GE(fd, 0);
    expectRefusedByTheLock(eval("locked", "--limit 2"), run);
    ::close(fd);  // as if it died: the file still names it
  }
  const Result r = eval("locked", "--limit 2 --no-report");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("taking over"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("pid 4242 on elsewhere, which is no longer running"), std::string::npos)
      << r.err;
  EXPECT_EQ(sortedResults("locked").size(), 2u);
  EXPECT_EQ(readFile(run / ".lock"), "") << "released at the end";
}

// A batch far beyond the episodes is capped at them: it once allocated 24 GB for 4 episodes.
TEST_F(EvalTest, BatchIsCappedAtTheEpisodes) {
  Result r = eval("capped", "--limit 4 --batch 100000");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(readFile(dir_ / "capped" / "config.json").find("\"batch_size\": 4,"),
            std::string::npos);
  EXPECT_EQ(sortedResults("capped").size(), 4u);
}

// The tiny reference CLIP model (random weights) drives the CLIP localizers in a real run: the
// results are the same with 1 thread and batch 1 as with 2 threads and batch 8.
TEST_F(EvalTest, ClipLocalizersRunBatchedAndDeterministic) {
  const std::string weights =
      std::string(" --clip-weights ") + COW_CLIP_FIXTURES + "/tiny-hf.safetensors --max-steps 40";
  const Result one = eval("gradcam1", "--localizer clip-gradcam --threads 1 --batch 1" + weights);
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const Result many = eval("gradcam8", "--localizer clip-gradcam --threads 2 --batch 8" + weights);
  ASSERT_EQ(many.exit_code, 0) << many.err;
  EXPECT_EQ(sortedResults("gradcam1"), sortedResults("gradcam8"));
  ASSERT_EQ(sortedResults("gradcam1").size(), 10u);
  EXPECT_NE(one.err.find("localizer clip-gradcam"), std::string::npos) << one.err;
  const std::string config = readFile(dir_ / "gradcam1" / "config.json");
  EXPECT_NE(config.find("\"method\": \"clip-gradcam\""), std::string::npos) << config;
  EXPECT_NE(config.find("tiny-hf.safetensors"), std::string::npos) << config;

  for (const char* method : {"clip-patch", "clip-lang"}) {
    const Result r = eval(method, std::string("--localizer ") + method +
                                      " --limit 3 --batch 3 --prompts vg" + weights);
    ASSERT_EQ(r.exit_code, 0) << method << r.err;
    EXPECT_EQ(sortedResults(method).size(), 3u) << method;
  }
}

TEST_F(EvalTest, LocalizeBenchOracleScoresOne) {
  const Result r = cow("localize-bench --preset robothor-like --episodes " + dataset().string() +
                       " --localizer oracle --out " + (dir_ / "loc").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("oracle on robothor-like: macro F1 1.000"), std::string::npos) << r.out;
  const std::string json = readFile(dir_ / "loc" / "localize.json");
  EXPECT_NE(json.find("\"macro_f1\": 1.0"), std::string::npos) << json;

  // A CLIP localizer runs on the same frames (random tiny weights: the score means nothing).
  const Result clip = cow("localize-bench --preset robothor-like --episodes " + dataset().string() +
                          " --localizer clip-patch --per-category 2" + " --clip-weights " +
                          COW_CLIP_FIXTURES + "/tiny-openclip.safetensors");
  ASSERT_EQ(clip.exit_code, 0) << clip.err;
  EXPECT_NE(clip.out.find("clip-patch on robothor-like: macro F1 "), std::string::npos) << clip.out;

  // Refused before any frame is rendered: no view point to try, and an --out that is a file.
  const std::string bench = "localize-bench --preset robothor-like --episodes " +
                            dataset().string() + " --localizer oracle";
  Result bad = cow(bench + " --view-points 0");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--view-points: must be at least 1"), std::string::npos) << bad.err;
  std::ofstream(dir_ / "a_file") << "x";
  bad = cow(bench + " --out " + (dir_ / "a_file").string());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--out " + (dir_ / "a_file").string() + ": is a file, not a folder"),
            std::string::npos)
      << bad.err;
  EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
  EXPECT_EQ(bad.out.find("macro F1"), std::string::npos) << "no work was done";
  // The same for cow eval, where it was a raw filesystem error with exit code 1.
  bad = eval("a_file", "");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find(": is a file, not a folder"), std::string::npos) << bad.err;
}

TEST_F(EvalTest, ClipCommandsClassifyAndDrawSaliency) {
  const std::string weights =
      std::string(" --clip-weights ") + COW_CLIP_FIXTURES + "/tiny-openclip.safetensors";
  const fs::path house = dir_ / "data" / "houses" / "robothor-like_val_0000.json";
  ASSERT_EQ(cow("render " + house.string() + " --out " + (dir_ / "view").string()).exit_code, 0);
  const fs::path image = dir_ / "view_rgb.png";
  ASSERT_TRUE(fs::exists(image));

  const Result classify = cow("clip classify " + image.string() +
                              " --labels \"plant, sofa,a blue stuffed cow\"" + weights);
  ASSERT_EQ(classify.exit_code, 0) << classify.err;
  std::istringstream lines(classify.out);
  std::string line;
  std::getline(lines, line);  // header
  double total = 0;
  int rows = 0;
  for (; std::getline(lines, line); ++rows) total += std::stod(line.substr(line.rfind(' ') + 1));
  EXPECT_EQ(rows, 3) << classify.out;
  EXPECT_NEAR(total, 1.0, 2e-4) << classify.out;
  EXPECT_NE(classify.out.find("a blue stuffed cow"), std::string::npos) << classify.out;

  for (const char* method : {"gradcam", "patch", "lang"}) {
    const fs::path out = dir_ / (std::string(method) + ".png");
    const Result r = cow("clip saliency " + image.string() + " --text plant --method " + method +
                         " --out " + out.string() + weights);
    ASSERT_EQ(r.exit_code, 0) << method << r.err;
    EXPECT_NE(r.out.find("confidence"), std::string::npos) << r.out;
    const cv::Mat png = cv::imread(out.string());
    ASSERT_FALSE(png.empty()) << method;
    EXPECT_EQ(png.cols, 2 * 224);  // the frame, then the map over it
    EXPECT_EQ(png.rows, 224);
  }

  // A threshold that is not a number was silently replaced by the preset's.
  for (const char* threshold : {"nan", "-0.5"}) {
    const Result r = cow("clip saliency " + image.string() + " --text plant --threshold " +
                         threshold + " --out " + (dir_ / "t.png").string() + weights);
    EXPECT_EQ(r.exit_code, 2) << threshold;
    EXPECT_NE(r.err.find("--threshold: must be a non-negative number"), std::string::npos) << r.err;
  }
  const Result with_threshold =
      cow("clip saliency " + image.string() + " --text plant --threshold 0.25 --out " +
          (dir_ / "t.png").string() + weights);
  ASSERT_EQ(with_threshold.exit_code, 0) << with_threshold.err;
  EXPECT_NE(with_threshold.out.find("(threshold 0.2500)"), std::string::npos) << with_threshold.out;

  const Result missing =
      cow("clip classify " + (dir_ / "nothing.png").string() + " --labels plant" + weights);
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.err.find("nothing.png: no such file"), std::string::npos) << missing.err;
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1)
      << "no OpenCV warning before our line: " << missing.err;

  // A PNG whose header claims 100000 x 100000 pixels: once a raw OpenCV assertion.
  const auto chunk = [](const std::string& type, const std::string& data) {
    std::string c;
    for (const uint32_t v : {static_cast<uint32_t>(data.size())})
      for (int shift = 24; shift >= 0; shift -= 8) c += static_cast<char>((v >> shift) & 0xff);
    const std::string body = type + data;
    c += body;
    const uint32_t crc = static_cast<uint32_t>(
        ::crc32(0, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size())));
    for (int shift = 24; shift >= 0; shift -= 8) c += static_cast<char>((crc >> shift) & 0xff);
    return c;
  };
  std::string header;
  for (const uint32_t side : {100000u, 100000u})
    for (int shift = 24; shift >= 0; shift -= 8)
      header += static_cast<char>((side >> shift) & 0xff);
  header += std::string("\x08\x02\x00\x00\x00", 5);  // 8-bit RGB
  const fs::path huge = dir_ / "huge.png";
  std::ofstream(huge, std::ios::binary)
      << "\x89PNG\r\n\x1a\n"
      << chunk("IHDR", header) << chunk("IDAT", std::string(16, '\0')) << chunk("IEND", "");
  const Result claimed = cow("clip classify " + huge.string() + " --labels plant" + weights);
  EXPECT_EQ(claimed.exit_code, 2);
  EXPECT_NE(claimed.err.find("huge.png: cannot be read as an image"), std::string::npos)
      << claimed.err;
  EXPECT_EQ(std::count(claimed.err.begin(), claimed.err.end(), '\n'), 1) << claimed.err;
}

}  // namespace

namespace {

TEST_F(EvalTest, ExploreBenchReportsVisitedCellsWithAndWithoutFailureCheck) {
  const Result r = cow("explore-bench --preset robothor-like --starts 2 --steps 40 --houses " +
                       (dir_ / "data" / "houses").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // One row per house and the mean: | house | visited | action % | visited | action % |
  std::istringstream table(r.out);
  int rows = 0;
  for (std::string line; std::getline(table, line);) {
    if (line.rfind("| robothor-like_val_", 0) != 0 && line.rfind("| mean |", 0) != 0) continue;
    ++rows;
    std::istringstream cells(line.substr(line.find('|', 1) + 1));
    double visited_fc = 0, success_fc = 0, visited = 0, success = 0;
    char bar = 0;
    cells >> visited_fc >> bar >> success_fc >> bar >> visited >> bar >> success;
    // The position is counted once a step: the start cell, plus at most one new cell for each
    // of the 28 steps left after the 12 turns of the initial spin.
    for (double v : {visited_fc, visited}) {
      EXPECT_GE(v, 1.0) << line;
      EXPECT_LE(v, 1.0 + 28) << line;
    }
    for (double s : {success_fc, success}) {
      EXPECT_GT(s, 50.0) << line;
      EXPECT_LE(s, 100.0) << line;
    }
  }
  EXPECT_EQ(rows, 3) << r.out;
}

// The random baseline explorer in both commands: it never spins first, and with the failure check
// it turns after a forward step the check flags, so fewer of its actions fail.
TEST_F(EvalTest, RandomExplorerRunsInExploreBenchAndEval) {
  const Result r =
      cow("explore-bench --preset robothor-like --starts 2 --steps 40 --explorer random "
          "--houses " +
          (dir_ / "data" / "houses").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("explorer random"), std::string::npos) << r.out;
  std::istringstream table(r.out);
  for (std::string line; std::getline(table, line);) {
    if (line.rfind("| mean |", 0) != 0) continue;
    std::istringstream cells(line.substr(line.find('|', 1) + 1));
    double visited_fc = 0, success_fc = 0, visited = 0, success = 0;
    char bar = 0;
    cells >> visited_fc >> bar >> success_fc >> bar >> visited >> bar >> success;
    EXPECT_GT(visited_fc, 1.0) << line;
    EXPECT_GT(visited, 1.0) << line;
    EXPECT_GT(success_fc, success) << line;
  }
  const Result run = eval("random", "--explorer random --limit 4 --max-steps 60 --no-report");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_EQ(sortedResults("random").size(), 4u);
  EXPECT_NE(readFile(dir_ / "random" / "config.json").find("\"explorer\": \"random\""),
            std::string::npos);
  const Result python = cow("explore-bench --preset robothor-like --explorer python --houses " +
                            (dir_ / "data" / "houses").string());
  EXPECT_EQ(python.exit_code, 2);
  EXPECT_NE(python.err.find("--explorer: python is the explorer of cow.evaluate"),
            std::string::npos)
      << python.err;
}

// Three runs started at once on a fresh cache (as MPI ranks or parallel jobs on one machine are):
// one of them generates the built-in benchmark while the others wait for it, and every file
// the three leave in the cache is whole (no torn or temporary file).
using SharedCacheTest = cow::testing::CliTest;

TEST_F(SharedCacheTest, ThreeProcessesFillTheCachesAtOnce) {
  const fs::path cache = dir_ / "cache";
  fs::create_directories(cache);
  // The application resources setup.sh extracted, shared with the user's cache.
  fs::create_directory_symlink(cow::cowCacheDir() / "sweethome3d", cache / "sweethome3d");
  std::string command;
  for (int k = 0; k < 3; ++k) {
    const std::string n = std::to_string(k);
    command += "(" +
               cowCommand(
                   "eval --preset robothor-like --limit 3 --batch 3 --threads 1 "
                   "--no-report --out " +
                       (dir_ / ("run" + n)).string(),
                   "COW_CACHE=" + cache.string()) +
               " >/dev/null 2>" + (dir_ / ("err" + n)).string() + "; echo $? >" +
               (dir_ / ("rc" + n)).string() + ") & ";
  }
  ASSERT_EQ(std::system((command + "wait").c_str()), 0);
  int generated = 0;
  for (int k = 0; k < 3; ++k) {
    const std::string n = std::to_string(k);
    const std::string err = readFile(dir_ / ("err" + n));
    EXPECT_EQ(readFile(dir_ / ("rc" + n)), "0\n") << err;
    generated +=
        err.find("generating the built-in robothor-like val episodes") != std::string::npos;
  }
  EXPECT_EQ(generated, 1) << "one process builds the benchmark, the others reuse it";
  const auto results = [&](const std::string& run) {
    return cow::testing::sortedResultLines(dir_ / run / "episodes.jsonl");
  };
  EXPECT_EQ(results("run1"), results("run0"));
  EXPECT_EQ(results("run2"), results("run0"));
  ASSERT_EQ(results("run0").size(), 3u);

  size_t models = 0, houses = 0;
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(cache / "models")) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.find(".tmp."), std::string::npos) << e.path();
    EXPECT_NE(e.path().extension(), ".lock") << "left behind: " << e.path();
    EXPECT_TRUE(cow::readCachedModel(e.path()).has_value()) << "torn: " << e.path();
    ++models;
  }
  EXPECT_GT(models, 20u) << "the houses' furniture was converted into the cache";
  const fs::path benchmark = cache / "benchmark" / "v1-robothor-like";
  for (const fs::directory_entry& e : fs::recursive_directory_iterator(benchmark)) {
    if (!e.is_regular_file()) continue;
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
    if (e.path().extension() == ".json" && e.path().parent_path().filename() == "houses") {
      EXPECT_NO_THROW(cow::readHouse(e.path())) << e.path();
      ++houses;
    }
  }
  EXPECT_EQ(houses, static_cast<size_t>(cow::kDefaultBenchmarkHouses));
  const size_t episodes = cow::readObjectNavDataset(benchmark / "episodes.json.gz").episodes.size();
  EXPECT_GT(episodes, 3u);
  EXPECT_LE(episodes,
            static_cast<size_t>(cow::kDefaultBenchmarkHouses * cow::kDefaultBenchmarkEpisodes));
}

}  // namespace
