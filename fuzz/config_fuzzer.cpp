// Configs: a config file's text, then (after a line "%%") one `--set key=value` per line. A
// config that is accepted is saved and read back to itself.
#include <nlohmann/json.hpp>

#include "engine/config.hpp"
#include "fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace cow;
  const std::string_view input = fuzz::asText(data, size);
  const size_t split = input.find("\n%%\n");
  const std::string_view file = input.substr(0, split);
  std::string_view overrides = split == std::string_view::npos ? "" : input.substr(split + 4);
  fuzz::refusedCleanly([&] {
    Config config = configFromText(file, "config.json");
    while (!overrides.empty()) {
      const size_t end = overrides.find('\n');
      const std::string_view line = overrides.substr(0, end);
      overrides = end == std::string_view::npos ? "" : overrides.substr(end + 1);
      fuzz::refusedCleanly([&] { applyOverride(config, line); });
    }
    const Config again =
        fuzz::mustRead([&] { return configFromText(toJson(config).dump(), "saved.json"); });
    fuzz::require(again == config, "a saved config reads back differently");
  });
  return 0;
}
