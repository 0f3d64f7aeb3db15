// cow report: one self-contained HTML page of one or more run folders (io/report.hpp), or of a
// cow profile folder (io/profile_report.hpp), written again from its files.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "engine/error.hpp"
#include "io/profile_report.hpp"
#include "io/report.hpp"
#include "tools/commands.hpp"

namespace cow::tools {

namespace {

struct ReportOptions {
  std::vector<std::string> runs;
  std::string out = "report.html";
};

}  // namespace

void registerReportCommand(CLI::App& app) {
  auto options = std::make_shared<ReportOptions>();
  CLI::App* cmd = app.add_subcommand(
      "report", "One self-contained HTML page of runs: configuration, summary, charts");
  cmd->add_option("runs", options->runs,
                  "Run folders written by cow eval, or one folder written by cow profile")
      ->required();
  cmd->add_option("--out", options->out, "The HTML page to write")->capture_default_str();
  cmd->callback([options] {
    std::vector<std::filesystem::path> runs(options->runs.begin(), options->runs.end());
    const std::filesystem::path profile = runs.front() / "profile.jsonl";
    if (std::filesystem::exists(profile)) {
      if (runs.size() > 1)
        throw Error(runs.front().string(),
                    "is a cow profile folder: its page is drawn alone, not beside other runs");
      writeProfileReport(profile, options->out);
    } else {
      writeRunReport(runs, options->out);
    }
    std::printf("report in %s\n", options->out.c_str());
  });
}

}  // namespace cow::tools
