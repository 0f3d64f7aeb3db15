// Tests of the procedural house generator (scenes/house_generator.hpp) on the installed
// catalog's metadata: determinism, coverage of each preset's categories, and the geometric
// promises (no overlaps, items inside their rooms, doors kept clear, every room reachable).
#include "scenes/house_generator.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <map>
#include <set>

#include "engine/error.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

const Catalog& catalog() {
  static const Catalog c = [] {
    CatalogPaths paths;
    paths.cache_dir = "/dev/null/no-model-cache";  // metadata only: no model loads
    return Catalog::open(paths);
  }();
  return c;
}

const CategoryTable& table() {
  static const CategoryTable t = CategoryTable::load();
  return t;
}

// The first houses of each preset's val split, generated once for all tests.
const std::vector<HouseSpec>& valHouses(std::string_view preset) {
  static std::map<std::string, std::vector<HouseSpec>, std::less<>> cache;
  auto it = cache.find(preset);
  if (it == cache.end()) {
    std::vector<HouseSpec> houses;
    for (int32_t i = 0; i < 10; ++i)
      houses.push_back(generateHouse(catalog(), table(), preset, "val", i));
    it = cache.emplace(std::string(preset), std::move(houses)).first;
  }
  return it->second;
}

struct Box {
  float x0, z0, x1, z1;
};

// The item's footprint from its size and yaw alone (the box around the turned rectangle).
Box footprint(const PlacedItem& p) {
  const float c = std::abs(std::cos(p.yaw)), s = std::abs(std::sin(p.yaw));
  const float hw = 0.5f * (p.size.x * c + p.size.z * s);
  const float hd = 0.5f * (p.size.x * s + p.size.z * c);
  return {p.position.x - hw, p.position.z - hd, p.position.x + hw, p.position.z + hd};
}

Box roomBox(const HouseRoom& r) {
  Box b{1e9f, 1e9f, -1e9f, -1e9f};
  for (Vec2f p : r.polygon) {
    b.x0 = std::min(b.x0, p.x);
    b.z0 = std::min(b.z0, p.y);
    b.x1 = std::max(b.x1, p.x);
    b.z1 = std::max(b.z1, p.y);
  }
  return b;
}

float overlapArea(const Box& a, const Box& b) {
  const float w = std::min(a.x1, b.x1) - std::max(a.x0, b.x0);
  const float d = std::min(a.z1, b.z1) - std::max(a.z0, b.z0);
  return w > 0 && d > 0 ? w * d : 0;
}

float distance(const Box& b, float x, float z) {
  const float dx = std::max({b.x0 - x, 0.0f, x - b.x1});
  const float dz = std::max({b.z0 - z, 0.0f, z - b.z1});
  return std::sqrt(dx * dx + dz * dz);
}

// Standing on the floor with a real height (rugs and mats lie flat and may be walked over).
bool floorStanding(const PlacedItem& p) {
  return p.support == 0 && p.position.y < 0.01f && p.size.y >= 0.05f;
}

TEST(HouseGenerator, SeedsOfSplitsAreDisjoint) {
  EXPECT_EQ(houseSeed("train", 0), 0u);
  EXPECT_EQ(houseSeed("val", 3), 1'000'003u);
  EXPECT_EQ(houseSeed("test", 999'999), 2'999'999u);
  EXPECT_LT(houseSeed("train", kHousesPerSplit - 1), houseSeed("val", 0));
  EXPECT_THROW(houseSeed("dev", 0), Error);
  EXPECT_THROW(houseSeed("val", -1), Error);
  EXPECT_THROW(houseSeed("val", kHousesPerSplit), Error);
  EXPECT_THROW(generateHouse(catalog(), table(), "mp3d-like", "val", 0), Error);
}

TEST(HouseGenerator, SameSeedGivesByteIdenticalJson) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    const std::string a = houseToJson(generateHouse(catalog(), table(), preset, "train", 5));
    const std::string b = houseToJson(generateHouse(catalog(), table(), preset, "train", 5));
    EXPECT_EQ(a, b) << preset;
    const std::string other = houseToJson(generateHouse(catalog(), table(), preset, "train", 6));
    EXPECT_NE(a, other) << preset;
  }
  // The preset is part of the stream: the same index of the two presets differs.
  EXPECT_NE(
      valHouses("habitat-like")[0].rooms.size() * 1000 + valHouses("habitat-like")[0].items.size(),
      valHouses("robothor-like")[0].rooms.size() * 1000 +
          valHouses("robothor-like")[0].items.size());
}

TEST(HouseGenerator, WrittenHouseReadsBackEqual) {
  const HouseSpec& s = valHouses("habitat-like")[1];
  const fs::path p =
      fs::temp_directory_path() / ("cow-gen-" + std::to_string(::getpid()) + ".json");
  writeHouse(p, s);
  const HouseSpec back = readHouse(p);
  EXPECT_TRUE(back == s);
  EXPECT_EQ(houseToJson(back), houseToJson(s));
  fs::remove(p);
}

TEST(HouseGenerator, EveryCategoryOccursInTheFirstValHouses) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    std::map<std::string, int> seen;
    for (const HouseSpec& h : valHouses(preset)) {
      for (const PlacedItem& p : h.items)
        if (!p.category.empty()) ++seen[p.category];
      for (const SubmeshInstance& s : h.submeshes) ++seen[s.category];
    }
    for (std::string_view c : presetCategories(preset))
      EXPECT_GT(seen[std::string(c)], 0) << preset << " has no " << c;
    // Nothing outside the preset's vocabulary is labelled.
    for (const auto& [c, n] : seen) {
      const auto cats = presetCategories(preset);
      EXPECT_NE(std::find(cats.begin(), cats.end(), c), cats.end()) << c;
    }
  }
}

TEST(HouseGenerator, RobothorHousesHoldSeveralObjects) {
  for (const HouseSpec& h : valHouses("robothor-like")) {
    std::set<std::string> kinds;
    for (const PlacedItem& p : h.items)
      if (!p.category.empty()) kinds.insert(p.category);
    for (const SubmeshInstance& s : h.submeshes) kinds.insert(s.category);
    EXPECT_GE(kinds.size(), 5u) << h.name();
  }
}

TEST(HouseGenerator, SizesAndRoomCountsFollowThePreset) {
  struct Expect {
    std::string_view preset;
    float min_area, max_area;
    size_t min_rooms, max_rooms;
  };
  for (const Expect e :
       {Expect{"habitat-like", 80, 150, 5, 9}, Expect{"robothor-like", 40, 70, 3, 5}}) {
    for (const HouseSpec& h : valHouses(e.preset)) {
      float area = 0;
      for (const HouseRoom& r : h.rooms) {
        const Box b = roomBox(r);
        area += (b.x1 - b.x0) * (b.z1 - b.z0);
        EXPECT_GE(std::min(b.x1 - b.x0, b.z1 - b.z0), 2.2f - 1e-3f) << h.name();
      }
      // The footprint is rounded to 10 cm on each side.
      EXPECT_GE(area, e.min_area - 2.5f) << h.name();
      EXPECT_LE(area, e.max_area + 2.5f) << h.name();
      EXPECT_GE(h.rooms.size(), e.min_rooms) << h.name();
      EXPECT_LE(h.rooms.size(), e.max_rooms) << h.name();
      EXPECT_GE(h.ceiling_height, 2.5f);
      EXPECT_LE(h.ceiling_height, 2.8f);
    }
  }
}

TEST(HouseGenerator, FloorFurnitureDoesNotOverlap) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (const HouseSpec& h : valHouses(preset)) {
      for (size_t i = 0; i < h.items.size(); ++i) {
        if (!floorStanding(h.items[i])) continue;
        for (size_t j = i + 1; j < h.items.size(); ++j) {
          if (!floorStanding(h.items[j])) continue;
          EXPECT_LT(overlapArea(footprint(h.items[i]), footprint(h.items[j])), 1e-4f)
              << h.name() << ": " << h.items[i].item_id << " and " << h.items[j].item_id;
        }
      }
    }
  }
}

TEST(HouseGenerator, EveryItemLiesInsideItsRoom) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (const HouseSpec& h : valHouses(preset)) {
      for (const PlacedItem& p : h.items) {
        ASSERT_GE(p.room, 0);
        ASSERT_LT(p.room, static_cast<int32_t>(h.rooms.size()));
        const Box r = roomBox(h.rooms[p.room]);
        const Box f = footprint(p);
        // Inside the faces of the walls, which are 5 cm in from the room outline.
        constexpr float kTol = 1e-3f;
        EXPECT_TRUE(f.x0 >= r.x0 + 0.05f - kTol && f.x1 <= r.x1 - 0.05f + kTol &&
                    f.z0 >= r.z0 + 0.05f - kTol && f.z1 <= r.z1 - 0.05f + kTol)
            << h.name() << ": " << p.item_id;
        EXPECT_LE(p.position.y + p.size.y, h.ceiling_height) << h.name() << ": " << p.item_id;
      }
    }
  }
}

TEST(HouseGenerator, ItemsOnSupportsStandOnTheirTop) {
  int on_supports = 0;
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (const HouseSpec& h : valHouses(preset)) {
      std::map<int32_t, const PlacedItem*> by_id;
      for (const PlacedItem& p : h.items) by_id[p.instance] = &p;
      for (const PlacedItem& p : h.items) {
        if (p.support == 0) continue;
        ++on_supports;
        ASSERT_TRUE(by_id.count(p.support)) << h.name();
        const PlacedItem& s = *by_id[p.support];
        EXPECT_NEAR(p.position.y, s.position.y + s.size.y, 1e-3f) << h.name() << " " << p.item_id;
        const Box top = footprint(s);
        EXPECT_TRUE(p.position.x > top.x0 && p.position.x < top.x1 && p.position.z > top.z0 &&
                    p.position.z < top.z1)
            << h.name() << " " << p.item_id << " on " << s.item_id;
      }
    }
  }
  EXPECT_GT(on_supports, 20);
}

TEST(HouseGenerator, DoorsAreNotBlocked) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (const HouseSpec& h : valHouses(preset)) {
      for (const HouseWall& w : h.walls) {
        const Vec2f u = (w.b - w.a) * (1.0f / length(w.b - w.a));
        for (const HouseDoor& d : w.doors) {
          const Vec2f c = w.a + u * d.offset;
          for (const PlacedItem& p : h.items) {
            if (p.position.y > d.height) continue;  // above the opening
            EXPECT_GE(distance(footprint(p), c.x, c.y), 0.5f)
                << h.name() << ": " << p.item_id << " at a door";
          }
        }
      }
    }
  }
}

TEST(HouseGenerator, EveryRoomIsReachableThroughDoors) {
  for (std::string_view preset : {"habitat-like", "robothor-like"}) {
    for (const HouseSpec& h : valHouses(preset)) {
      const size_t n = h.rooms.size();
      std::vector<std::vector<int32_t>> next(n);
      for (const HouseWall& w : h.walls) {
        if (w.doors.empty()) continue;
        // A door leads between two rooms, never outside, and fits its wall.
        ASSERT_GE(w.rooms[0], 0) << h.name();
        ASSERT_GE(w.rooms[1], 0) << h.name();
        for (const HouseDoor& d : w.doors) {
          EXPECT_GE(d.offset - d.width / 2, 0.0f);
          EXPECT_LE(d.offset + d.width / 2, length(w.b - w.a));
          EXPECT_NEAR(d.width, 0.9f, 1e-6f);
          EXPECT_NEAR(d.height, 2.0f, 1e-6f);
        }
        next[w.rooms[0]].push_back(w.rooms[1]);
        next[w.rooms[1]].push_back(w.rooms[0]);
      }
      std::vector<int> seen(n, 0);
      std::vector<int32_t> stack = {0};
      seen[0] = 1;
      while (!stack.empty()) {
        const int32_t r = stack.back();
        stack.pop_back();
        for (int32_t o : next[r])
          if (!seen[o]) seen[o] = 1, stack.push_back(o);
      }
      for (size_t r = 0; r < n; ++r) EXPECT_TRUE(seen[r]) << h.name() << " room " << r;
    }
  }
}

TEST(HouseGenerator, WallsEncloseEveryRoom) {
  // Each room's outline is covered by walls on all four sides: their lengths along the
  // room's edges add up to its perimeter.
  for (const HouseSpec& h : valHouses("habitat-like")) {
    std::vector<float> covered(h.rooms.size(), 0);
    for (const HouseWall& w : h.walls) {
      for (int s = 0; s < 2; ++s) {
        if (w.rooms[s] < 0) continue;
        const Box r = roomBox(h.rooms[w.rooms[s]]);
        const bool along_x = w.a.y == w.b.y;
        const float lo = along_x ? std::max(std::min(w.a.x, w.b.x), r.x0)
                                 : std::max(std::min(w.a.y, w.b.y), r.z0);
        const float hi = along_x ? std::min(std::max(w.a.x, w.b.x), r.x1)
                                 : std::min(std::max(w.a.y, w.b.y), r.z1);
        covered[w.rooms[s]] += std::max(0.0f, hi - lo);
      }
    }
    for (size_t i = 0; i < h.rooms.size(); ++i) {
      const Box r = roomBox(h.rooms[i]);
      EXPECT_NEAR(covered[i], 2 * ((r.x1 - r.x0) + (r.z1 - r.z0)), 1e-3f) << h.name() << " " << i;
    }
  }
}

TEST(HouseGenerator, RoomsGetTexturesOfTheirKind) {
  std::set<std::string> floors, walls;
  for (const Catalog::TileTexture& t : catalog().textures())
    (t.category == "Floor" ? floors : walls).insert(t.id);
  for (const HouseSpec& h : valHouses("habitat-like"))
    for (const HouseRoom& r : h.rooms) {
      EXPECT_TRUE(floors.count(r.floor_texture)) << r.floor_texture;
      EXPECT_TRUE(walls.count(r.wall_texture)) << r.wall_texture;
    }
}

}  // namespace
}  // namespace cow
