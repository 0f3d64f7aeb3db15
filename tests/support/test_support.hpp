// Helpers the test binaries share: scratch folders, the message of an expected error, the catalog
// with the build tree's model cache, and a small hand-made house.
#pragma once

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

#include <gtest/gtest.h>

#include "engine/error.hpp"
#include "scenes/catalog.hpp"
#include "scenes/house.hpp"

namespace cow::testing {

// A fresh folder under the system temp dir, removed with its contents at the end of its scope.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "cow-test") {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            (prefix + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// The message of the cow::Error that `f` throws ("" and a test failure when it throws none).
template <typename F>
std::string errorOf(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no cow::Error thrown";
  return "";
}

// The installed catalogs, with models cached in the build tree (shared by the tests that load
// real models, never the user's cache).
inline Catalog testCatalog() {
  CatalogPaths paths;
  paths.cache_dir = COW_TEST_MODEL_CACHE;
  return Catalog::open(paths);
}

// One 4 m x 3 m living room (instances: floor 1, ceiling 2, walls 3-6) with its walls on the
// outline, counter-clockwise in (x, z) so the room lies on the side of (-dz, dx), and a door
// centred 1.25 m along the low-z wall. No items.
inline HouseSpec oneRoomShell() {
  HouseSpec s;
  s.preset = "habitat-like";
  s.split = "val";
  s.ceiling_height = 2.6f;
  HouseRoom r;
  r.type = "living";
  r.polygon = {{0, 3}, {4, 3}, {4, 0}, {0, 0}};
  r.floor_texture = "eTeks#woodenFloor";
  r.wall_texture = "eTeks#roughcast";
  r.floor_instance = 1;
  r.ceiling_instance = 2;
  s.rooms.push_back(r);
  const Vec2f corners[5] = {{0, 0}, {4, 0}, {4, 3}, {0, 3}, {0, 0}};
  for (int i = 0; i < 4; ++i) {
    HouseWall w;
    w.a = corners[i];
    w.b = corners[i + 1];
    w.height = 2.6f;
    w.rooms = {0, -1};
    w.instance = 3 + i;
    if (i == 0) w.doors.push_back({1.25f, 0.9f, 2.0f});
    s.walls.push_back(w);
  }
  return s;
}

}  // namespace cow::testing
