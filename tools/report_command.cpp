// cow report: one self-contained HTML page of one or more run folders (io/report.hpp).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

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
  cmd->add_option("runs", options->runs, "Run folders written by cow eval")->required();
  cmd->add_option("--out", options->out, "The HTML page to write")->capture_default_str();
  cmd->callback([options] {
    std::vector<std::filesystem::path> runs(options->runs.begin(), options->runs.end());
    writeRunReport(runs, options->out);
    std::printf("report in %s\n", options->out.c_str());
  });
}

}  // namespace cow::tools
