// The HTML report of one or more evaluation runs: one self-contained page (inline CSS and SVG
// charts, images as data URIs, no script and nothing fetched) with each run's configuration, its
// summary tables (the numbers of summary.json, formatted as summary.md formats them), per-category
// bar charts, histograms of episode length and of the distance to goal at failure, the outcome
// counts and links to the episode videos; several runs are compared side by side, and runs of the
// two presets with the same localizer, prompts and explorer are paired into CoW's Figure 5
// scatter (a colour per explorer).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace cow {

// The page for `runs` (RUN_DIRs as cow eval writes them: summary.json is required, config.json,
// episodes.jsonl and videos/*.mp4 are used when present). Links to videos are relative to
// `page_dir`, the folder the page will be written to. A missing run folder, a missing or
// malformed summary.json, config.json or episodes.jsonl raise cow::Error naming the file.
std::string runReportHtml(const std::vector<std::filesystem::path>& runs,
                          const std::filesystem::path& page_dir);

// Writes runReportHtml() to `out` (its folder is created); cow::Error naming the file when the
// input is bad or the page cannot be written.
void writeRunReport(const std::vector<std::filesystem::path>& runs,
                    const std::filesystem::path& out);

}  // namespace cow
