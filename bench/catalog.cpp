// Model loading: the same 50 catalog models (spread over all catalogs) loaded cold (OBJ, MTL and
// textures parsed from the zips, cache written) and then warm (from the binary cache), in one
// run so the speed-up is a ratio. Prints one JSON line per pass.
// Usage: bench_catalog [models, default 50]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "bench/bench_util.hpp"
#include "scenes/catalog.hpp"

int main(int argc, char** argv) {
  using namespace cow;
  namespace fs = std::filesystem;
  const size_t count = argc > 1 ? static_cast<size_t>(std::atoi(argv[1])) : 50;
  const fs::path cache =
      fs::temp_directory_path() / ("cow_bench_catalog_" + std::to_string(::getpid()));
  fs::remove_all(cache);
  CatalogPaths paths;
  paths.cache_dir = cache;
  std::vector<std::string> ids;
  {
    const Catalog catalog = Catalog::open(paths);
    const auto& items = catalog.items();
    const size_t step = std::max<size_t>(1, items.size() / count);
    for (size_t i = 0; i < items.size() && ids.size() < count; i += step)
      ids.push_back(items[i].id);
  }
  for (const char* pass : {"cold", "warm"}) {
    const double t0 = bench::now();
    const Catalog catalog = Catalog::open(paths);  // a fresh catalog: no models in memory
    const double t1 = bench::now();
    size_t triangles = 0, loaded = 0;
    for (const std::string& id : ids) {
      if (const auto model = catalog.model(id)) {
        triangles += model->triangles.size();
        ++loaded;
      }
    }
    const double t2 = bench::now();
    std::printf(
        "{\"bench\":\"catalog\",\"pass\":\"%s\",\"open_s\":%.3f,\"models\":%zu,\"loaded\":%zu,"
        "\"triangles\":%zu,\"load_s\":%.3f}\n",
        pass, t1 - t0, ids.size(), loaded, triangles, t2 - t1);
    std::fflush(stdout);
  }
  fs::remove_all(cache);
  return 0;
}
