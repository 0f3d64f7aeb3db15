// `mpirun -np N cow eval` against one process on the same episodes: byte-identical result lines
// and summary whatever the ranks, batch and threads; a killed mpirun resumes to the same
// results; a rank's malformed house stops the job with exit 2 and its file named; the run
// folder's lock refuses a second run. OpenMPI runs as root here only with its two variables.
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "tests/tools/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using cow::testing::readFile;
using cow::testing::Result;
using cow::testing::sortedResultLines;

const std::string kMpiEnv = "env OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1";

// 2 houses x 10 episodes: enough for a kill to land mid-run.
class MpiEvalTest : public cow::testing::SmallDatasetTest {
 protected:
  MpiEvalTest() : SmallDatasetTest(2, 10) {}

  std::string evalArgs(const fs::path& episodes, const std::string& run,
                       const std::string& extra) const {
    return "eval --preset robothor-like --episodes " + episodes.string() + " --out " +
           (dir_ / run).string() + " --no-report " + extra;
  }
  // `mpirun -np RANKS cow eval ...` as a shell command.
  std::string mpirunCommand(int ranks, const fs::path& episodes, const std::string& run,
                            const std::string& extra) const {
    return kMpiEnv + " " + COW_MPIRUN + " -np " + std::to_string(ranks) + " --oversubscribe " +
           COW_BINARY + " " + evalArgs(episodes, run, extra);
  }
  Result mpirun(int ranks, const std::string& run, const std::string& extra,
                const fs::path& episodes = {}) {
    return shell(mpirunCommand(ranks, episodes.empty() ? dataset() : episodes, run, extra));
  }
  std::vector<std::string> sortedResults(const std::string& run) const {
    return sortedResultLines(dir_ / run / "episodes.jsonl");
  }
};

TEST_F(MpiEvalTest, RanksGiveTheResultsOfOneProcess) {
  const Result one = cow(evalArgs(dataset(), "one", "--batch 2 --threads 1"));
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const std::vector<std::string> expected = sortedResults("one");
  ASSERT_EQ(expected.size(), 20u);
  const std::string summary = readFile(dir_ / "one" / "summary.json");
  struct Layout {
    int ranks;
    std::string flags;
  };
  const std::vector<Layout> layouts = {{3, "--batch 1 --threads 1 --video 6"},
                                       {2, "--batch 4 --threads 2"},
                                       {3, "--batch 3 --threads 1"}};
  for (size_t i = 0; i < layouts.size(); ++i) {
    const Layout& layout = layouts[i];
    const std::string run = "layout" + std::to_string(i);
    const Result r = mpirun(layout.ranks, run, layout.flags);
    ASSERT_EQ(r.exit_code, 0) << layout.flags << "\n" << r.err;
    EXPECT_EQ(sortedResults(run), expected) << layout.ranks << " ranks, " << layout.flags;
    EXPECT_EQ(readFile(dir_ / run / "summary.json"), summary) << layout.flags;
    // One progress and summary, from rank 0; the others ran episodes too.
    EXPECT_NE(r.err.find("ranks: " + std::to_string(layout.ranks) + "; the others ran "),
              std::string::npos)
        << r.err;
    EXPECT_EQ(r.err.find("the others ran 0 episodes"), std::string::npos) << r.err;
    size_t tables = 0;
    for (size_t at = 0; (at = r.out.find("| overall |", at)) != std::string::npos; ++at) ++tables;
    EXPECT_EQ(tables, 1u) << r.out;
    EXPECT_EQ(readFile(dir_ / run / ".lock"), "") << "released at the end";
    // Each rank writes the videos of the episodes it ran into RUN/videos.
    if (i == 0) {
      for (int episode = 0; episode < 6; ++episode)
        EXPECT_TRUE(
            fs::exists(dir_ / run / "videos" / ("episode_" + std::to_string(episode) + ".mp4")))
            << episode;
    }
  }
}

// The pid of rank `rank` of the job writing `run` (its environment names its rank), or 0.
pid_t rankPid(const fs::path& run, int rank) {
  const std::string wanted_rank = "OMPI_COMM_WORLD_RANK=" + std::to_string(rank);
  for (const fs::directory_entry& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmdline = readFile(e.path() / "cmdline");
    std::replace(cmdline.begin(), cmdline.end(), '\0', ' ');
    if (cmdline.find(COW_BINARY) != 0 ||
        cmdline.find(" " + run.string() + " ") == std::string::npos)
      continue;
    std::string environ = readFile(e.path() / "environ");
    std::replace(environ.begin(), environ.end(), '\0', '\n');
    if (("\n" + environ).find("\n" + wanted_rank + "\n") != std::string::npos)
      return static_cast<pid_t>(std::stol(name));
  }
  return 0;
}

// Killing the job, whether mpirun (SIGTERM, as Ctrl-C or scancel do) or one rank (SIGKILL, as a
// lost node), loses only the episodes in flight: --resume completes the run with the results of
// an uninterrupted one, and no rank outlives the job.
TEST_F(MpiEvalTest, AKilledJobResumesToTheResultsOfAnUninterruptedRun) {
  ASSERT_EQ(cow(evalArgs(dataset(), "whole", "--batch 2 --threads 1")).exit_code, 0);
  const std::vector<std::string> whole = sortedResults("whole");
  for (const bool kill_a_rank : {false, true}) {
    const std::string name = kill_a_rank ? "rank_killed" : "mpirun_killed";
    const fs::path run = dir_ / name;
    // (mpirun replaces the shell, so that the signal reaches it)
    const pid_t pid = start(mpirunCommand(3, dataset(), name, "--batch 1 --threads 1"));
    ASSERT_GE(pid, 0);
    waitForResults(run, 2);
    if (kill_a_rank) {
      const pid_t rank = rankPid(run, 1);
      ASSERT_GT(rank, 0) << "rank 1 of " << run;
      ASSERT_EQ(::kill(rank, SIGKILL), 0);
    } else {
      ASSERT_EQ(::kill(pid, SIGTERM), 0);
    }
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << name << ": reported";
    EXPECT_EQ(rankPid(run, 0), 0) << name << ": rank 0 outlived mpirun";
    const size_t done = sortedResults(name).size();
    ASSERT_GE(done, 2u) << name;
    ASSERT_LT(done, 20u) << name << ": the run finished before the kill";

    const Result resumed = mpirun(3, name, "--batch 2 --threads 1 --resume");
    ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
    EXPECT_EQ(sortedResults(name), whole) << name;
    EXPECT_EQ(readFile(run / "summary.json"), readFile(dir_ / "whole" / "summary.json")) << name;
  }
}

TEST_F(MpiEvalTest, AMalformedHouseOnARankEndsTheJobWithItsFileNamed) {
  const Result good = cow(evalArgs(dataset(), "good", "--batch 2 --threads 1"));
  ASSERT_EQ(good.exit_code, 0) << good.err;
  const std::vector<std::string> expected = sortedResults("good");
  // The same episodes with the second house broken: whichever rank is handed one of its
  // episodes fails on it.
  const fs::path bad = dir_ / "bad";
  fs::create_directories(bad);
  fs::copy(houses(), bad / "houses");
  fs::copy_file(dataset(), bad / "episodes.json.gz");
  const fs::path broken = bad / "houses" / "robothor-like_val_0001.json";
  ASSERT_TRUE(fs::exists(broken));
  std::ofstream(broken, std::ios::trunc) << "{\"rooms\": [";
  const Result r = mpirun(3, "broken", "--batch 1 --threads 1", bad / "episodes.json.gz");
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("cow: " + broken.string() + ": malformed JSON"), std::string::npos) << r.err;
  // Every line written is whole and is the line of that episode in a clean run.
  const std::vector<std::string> written = sortedResults("broken");
  EXPECT_LT(written.size(), expected.size());
  for (const std::string& line : written)
    EXPECT_NE(std::find(expected.begin(), expected.end(), line), expected.end()) << line;
  const std::string log = readFile(dir_ / "broken" / "episodes.jsonl");
  EXPECT_TRUE(log.empty() || log.back() == '\n');
}

TEST_F(MpiEvalTest, TheRunFolderLockRefusesASecondRun) {
  const fs::path run = dir_ / "locked";
  const int fd = holdRunLock(run, "pid 4242 on elsewhere\n");
  ASSERT_GE(fd, 0);
  expectRefusedByTheLock(mpirun(3, "locked", "--limit 4"), run);
  ::close(fd);
}

// Setup errors on every rank (weights missing everywhere) are reported once, by rank 0.
TEST_F(MpiEvalTest, AnErrorEveryRankHasIsReportedOnce) {
  const Result r =
      mpirun(3, "noweights",
             "--localizer clip-lang --clip-weights " + (dir_ / "none.safetensors").string());
  EXPECT_EQ(r.exit_code, 2);
  const std::string line = "cow: --clip-weights: no CLIP weights at";
  const size_t first = r.err.find(line);
  EXPECT_NE(first, std::string::npos) << r.err;
  EXPECT_EQ(r.err.find(line, first + 1), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "noweights" / "episodes.jsonl"));
}

// tools/slurm/eval.sbatch, run as sbatch would run it, with an srun that records its arguments
// and starts the tasks with mpirun (no Slurm here): cow eval gets the script's arguments and
// --threads from --cpus-per-task, and the run gives one process's results.
TEST_F(MpiEvalTest, TheSlurmScriptStartsARankPerTaskThroughSrun) {
  const Result one = cow(evalArgs(dataset(), "one", "--batch 2 --threads 1"));
  ASSERT_EQ(one.exit_code, 0) << one.err;
  const fs::path script =
      fs::path(__FILE__).parent_path().parent_path().parent_path() / "tools/slurm/eval.sbatch";
  ASSERT_TRUE(fs::exists(script)) << script;
  const fs::path bin = dir_ / "bin";
  fs::create_directories(bin);
  const fs::path args = dir_ / "srun_args.txt";
  std::ofstream(bin / "srun")
      << "#!/bin/sh\necho \"$@\" > " << args.string()
      << "\nwhile [ \"${1#--}\" != \"$1\" ]; do shift; done\n"  // srun's own options
      << "exec " << kMpiEnv << " " << COW_MPIRUN
      << " -np \"$SLURM_NTASKS\" --oversubscribe \"$@\"\n";
  fs::permissions(bin / "srun", fs::perms::owner_all);
  const Result r = shell(
      "PATH=" + bin.string() + ":$PATH SLURM_NTASKS=3 SLURM_CPUS_PER_TASK=2 COW=" + COW_BINARY +
      " bash " + script.string() + " " + evalArgs(dataset(), "slurm", "--batch 2").substr(5));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string recorded = readFile(args);
  EXPECT_EQ(recorded.rfind("--mpi=pmix --kill-on-bad-exit=1 --cpu-bind=cores " +
                               std::string(COW_BINARY) + " eval --threads 2 --preset robothor-like",
                           0),
            0u)
      << recorded;
  EXPECT_NE(r.err.find("ranks: 3;"), std::string::npos) << r.err;
  EXPECT_EQ(sortedResults("slurm"), sortedResults("one"));
}

}  // namespace
