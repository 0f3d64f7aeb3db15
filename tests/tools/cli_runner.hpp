// Runs the built `cow` binary as a user does, in a scratch folder per test, and captures its
// exit code, stdout and stderr.
#pragma once

#include <fcntl.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace cow::testing {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string out, err;
};

inline std::string readFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// An episodes.jsonl's lines sorted by episode index (they are written in finishing order).
inline std::vector<std::string> sortedResultLines(const fs::path& log) {
  std::istringstream in(readFile(log));
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) lines.push_back(line);
  const auto index = [](const std::string& line) {
    return std::stoll(line.substr(line.find("\"index\":") + 8));
  };
  std::sort(lines.begin(), lines.end(),
            [&](const std::string& a, const std::string& b) { return index(a) < index(b); });
  return lines;
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() /
        ("cow_cli_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
         "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The shell command that runs `cow ARGS` with optional environment assignments in front.
  static std::string cowCommand(const std::string& args, const std::string& env = "") {
    return env + " " + COW_BINARY + " " + args;
  }

  // Runs `cow ARGS` and waits for it.
  Result cow(const std::string& args, const std::string& env = "") {
    return shell(cowCommand(args, env));
  }

  // Runs a shell command and waits for it.
  Result shell(const std::string& command) {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const int status =
        std::system((command + " >" + out.string() + " 2>" + err.string() + " </dev/null").c_str());
    Result r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readFile(out);
    r.err = readFile(err);
    return r;
  }

  // Starts `sh -c "exec COMMAND"` in the background, its output in dir_/out.txt and err.txt;
  // returns its pid (the command's own, for a signal to reach it).
  pid_t start(const std::string& command) {
    const std::string line = "exec " + command + " >" + (dir_ / "out.txt").string() + " 2>" +
                             (dir_ / "err.txt").string() + " </dev/null";
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::execl("/bin/sh", "sh", "-c", line.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    return pid;
  }

  // Holds RUN/.lock as a live cow eval does, the file naming `holder`; returns its descriptor
  // (closing it releases the lock, the file still naming the holder, as if it died), -1 if not.
  static int holdRunLock(const fs::path& run, const std::string& holder) {
    fs::create_directories(run);
    const int fd = ::open((run / ".lock").c_str(), O_RDWR | O_CREAT, 0644);
    if (fd < 0) return -1;
    const bool held =
        ::write(fd, holder.data(), holder.size()) == static_cast<ssize_t>(holder.size()) &&
        ::flock(fd, LOCK_EX | LOCK_NB) == 0;
    if (!held) ::close(fd);
    return held ? fd : -1;
  }

  // `r` is the refusal of a run whose folder holdRunLock(run, "pid 4242 on elsewhere\n") holds:
  // exit 2, the holder named, nothing written.
  static void expectRefusedByTheLock(const Result& r, const fs::path& run) {
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find(".lock: another cow eval (pid 4242 on elsewhere) is writing this run "
                         "folder"),
              std::string::npos)
        << r.err;
    EXPECT_FALSE(fs::exists(run / "episodes.jsonl"));
  }

  // Waits (at most 120 s) until RUN/episodes.jsonl holds `lines` lines; returns how many it has.
  static size_t waitForResults(const fs::path& run, size_t lines) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    size_t written = 0;
    while (std::chrono::steady_clock::now() < deadline && written < lines) {
      const std::string log =
          fs::exists(run / "episodes.jsonl") ? readFile(run / "episodes.jsonl") : std::string();
      written = static_cast<size_t>(std::count(log.begin(), log.end(), '\n'));
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return written;
  }

  static int lineCount(const std::string& text) {
    int n = 0;
    for (char c : text) n += c == '\n';
    return n;
  }

  fs::path dir_;
};

// A CLI test with a small generated dataset in its folder: robothor-like val houses
// (data/houses, 2 unless a test asks for another size) and episodes in each
// (data/episodes.json.gz, 5 per house).
class SmallDatasetTest : public CliTest {
 protected:
  explicit SmallDatasetTest(int house_count = 2, int episodes_per_house = 5)
      : house_count_(house_count), episodes_per_house_(episodes_per_house) {}
  void SetUp() override {
    CliTest::SetUp();
    ASSERT_EQ(cow("scenes gen --preset robothor-like --split val --count " +
                  std::to_string(house_count_) + " --out " + houses().string())
                  .exit_code,
              0);
    const Result gen =
        cow("episodes gen --preset robothor-like --split val --houses " + houses().string() +
            " --per-house " + std::to_string(episodes_per_house_) + " --out " + dataset().string());
    ASSERT_EQ(gen.exit_code, 0) << gen.err;
  }
  fs::path houses() const { return dir_ / "data" / "houses"; }
  fs::path dataset() const { return dir_ / "data" / "episodes.json.gz"; }

 private:
  int house_count_, episodes_per_house_;
};

}  // namespace cow::testing
