// The `cow` subcommands, one file each; every register function adds its subcommand (with its
// options and a callback) to the app.
#pragma once

#include <CLI/CLI.hpp>

namespace cow::tools {

void registerScenesCommand(CLI::App& app);        // cow scenes gen|stats  (scenes_command.cpp)
void registerRenderCommand(CLI::App& app);        // cow render            (render_command.cpp)
void registerRenderMapCommand(CLI::App& app);     // cow render-map    (render_map_command.cpp)
void registerEpisodesCommand(CLI::App& app);      // cow episodes gen|stats  (episodes_command.cpp)
void registerEvalCommand(CLI::App& app);          // cow eval              (eval_command.cpp)
void registerExploreBenchCommand(CLI::App& app);  // cow explore-bench  (explore_bench_command.cpp)
void registerClipCommand(CLI::App& app);          // cow clip classify|saliency  (clip_command.cpp)
void registerReportCommand(CLI::App& app);        // cow report            (report_command.cpp)
void registerProfileCommand(CLI::App& app);       // cow profile           (profile_command.cpp)
void registerLocalizeBenchCommand(
    CLI::App& app);  // cow localize-bench  (localize_bench_command.cpp)

}  // namespace cow::tools
