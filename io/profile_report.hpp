// The page of a cow profile run: one self-contained HTML file (inline CSS and SVG, nothing
// fetched) with steps/s against batch size (a line per thread count), each configuration's wall
// time stacked by system, and the table of every figure (steps/s, per-slot memory, house
// preparation, each system's share and items/s), from OUT/profile.jsonl.
#pragma once

#include <filesystem>
#include <string>

namespace cow {

// The page for the text of a profile.jsonl (each line as run/profile.hpp's throughputToJson
// writes it, with the run's preset, localizer, explorer and processor); `source` names the file
// in errors: a malformed line or one missing a field raises cow::Error naming the file, the
// line and the field.
std::string profileReportHtml(const std::string& jsonl, const std::string& source);

// Reads `profile_jsonl` and writes its page to `out`; cow::Error naming the file that is bad or
// cannot be written.
void writeProfileReport(const std::filesystem::path& profile_jsonl,
                        const std::filesystem::path& out);

}  // namespace cow
