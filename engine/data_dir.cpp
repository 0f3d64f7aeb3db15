#include "engine/data_dir.hpp"

#include <cstdlib>

namespace cow {

std::filesystem::path dataDir() {
  if (const char* env = std::getenv("COW_DATA_DIR"); env != nullptr && *env != '\0') return env;
  return COW_SOURCE_DATA_DIR;
}

}  // namespace cow
