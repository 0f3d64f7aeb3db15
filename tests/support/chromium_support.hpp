// Headless Chromium for the tests that check pages in a real browser (.ci/run installs it;
// elsewhere those tests skip with kNoChromium).
#pragma once

#include <filesystem>
#include <string>

namespace cow::testing {

inline constexpr const char* kChromium = "/usr/bin/chromium";
inline constexpr const char* kNoChromium =
    "Chromium is not installed (apt-get install chromium chromium-driver): the browser check did "
    "not run";

inline bool chromiumInstalled() { return std::filesystem::exists(kChromium); }

// The start of a command line running headless Chromium with a fresh profile in `profile`, at
// most 120 s; append the action (--dump-dom URL, --screenshot=...).
inline std::string headlessChromium(const std::filesystem::path& profile) {
  return std::string("timeout 120 ") + kChromium +
         " --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking"
         " --disable-component-update --disable-sync --user-data-dir=" +
         profile.string();
}

}  // namespace cow::testing
