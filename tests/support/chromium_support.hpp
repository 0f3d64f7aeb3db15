// Headless Chromium for the tests that check pages in a real browser. tools/setup.sh installs
// it, so a missing browser is a failure of the set-up, never a skipped test.
#pragma once

#include <filesystem>
#include <string>

namespace cow::testing {

inline constexpr const char* kChromium = "/usr/bin/chromium";
inline constexpr const char* kNoChromium =
    "Chromium is not installed at /usr/bin/chromium: run tools/setup.sh (it installs Debian's "
    "chromium package)";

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
