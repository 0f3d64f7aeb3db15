// The `cow` command: zero-shot object navigation engine. Bad input of any kind ends in one line
// on stderr naming the file and the problem, with exit code 2.
#include <cstdio>
#include <exception>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>

#include "engine/error.hpp"
#include "tools/commands.hpp"
#include "tools/common.hpp"

int main(int argc, char** argv) {
  // Library chatter (OpenCV's warnings about a file it could not read) never reaches the user:
  // every problem is reported once, by us.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  CLI::App app{"cow: CLIP on Wheels, a batched engine for zero-shot object navigation", "cow"};
  app.require_subcommand(1);
  app.set_help_all_flag("--help-all", "Print help for every subcommand");
  cow::tools::registerScenesCommand(app);
  cow::tools::registerRenderCommand(app);
  cow::tools::registerRenderMapCommand(app);
  cow::tools::registerEpisodesCommand(app);
  cow::tools::registerEvalCommand(app);
  cow::tools::registerExploreBenchCommand(app);
  cow::tools::registerClipCommand(app);
  cow::tools::registerReportCommand(app);
  cow::tools::registerLocalizeBenchCommand(app);
  cow::tools::registerProfileCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : cow::kUserErrorExitCode;
  } catch (const cow::tools::Interrupted& e) {
    return 128 + e.signal;
  } catch (const cow::Error& e) {
    std::fprintf(stderr, "cow: %s\n", e.what());
    return cow::kUserErrorExitCode;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cow: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
