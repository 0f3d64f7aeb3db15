// A house spec: the JSON document that fully describes a generated house (rooms, walls with
// door openings, placed catalog items, sub-mesh and structural instances). buildScene() turns
// it into the same Scene, instance ids and categories every time it is reloaded.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/math.hpp"

namespace cow {

inline constexpr int32_t kHouseFormatVersion = 1;

struct HouseRoom {
  std::string type;            // "living", "kitchen", "bedroom", "bathroom", "office"...
  std::vector<Vec2f> polygon;  // (x, z) metres, counter-clockwise seen from above (+Y)
  std::string floor_texture;   // Catalog::textures() id, "" for a plain colour
  std::string wall_texture;    // the walls' faces on this room's side
  int32_t floor_instance = 0;
  int32_t ceiling_instance = 0;
};

// An opening through a wall from the floor up to `height`.
struct HouseDoor {
  float offset = 0;  // metres from the wall's `a` end to the opening's centre, along the wall
  float width = 0.9f;
  float height = 2.0f;
};

// A straight wall centred on the segment a-b, from the floor up to `height`.
struct HouseWall {
  Vec2f a, b;  // (x, z) metres
  float thickness = 0.1f;
  float height = 2.6f;
  // rooms[0] lies on the side of the normal (-(b-a).z, (b-a).x) (in x, z), rooms[1] on the
  // other side; -1 is outside the house.
  std::array<int32_t, 2> rooms{-1, -1};
  std::vector<HouseDoor> doors;  // ordered by offset, not overlapping
  int32_t instance = 0;
};

// A catalog item placed in the house. The model is fitted to `size`, turned by `yaw` about +Y
// (its front faces +Z in model space), then its bottom centre is moved to `position`.
struct PlacedItem {
  int32_t instance = 0;
  std::string item_id;   // catalog item id
  std::string category;  // benchmark category of the preset, "" for plain furniture
  std::string role;      // how the generator placed it ("bed", "surface_object"...)
  int32_t room = -1;     // index into HouseSpec::rooms
  Vec3f position;        // bottom centre, metres (y: floor, elevation or support height)
  float yaw = 0;         // radians
  Vec3f size;            // width (x), height (y), depth (z) in metres, before the yaw
  int32_t support = 0;   // instance it stands on, 0: the floor or a wall
};

// Part of a placed item's model that is an instance of its own (a sofa's cushions, the TV of a
// TV unit): the item's triangles whose OBJ group (selector "og") or material ("mtl") name is
// one of `parts`.
struct SubmeshInstance {
  int32_t instance = 0;
  int32_t item_instance = 0;  // PlacedItem::instance of the host
  std::string category;
  std::string selector;  // "og" or "mtl"
  std::vector<std::string> parts;
};

struct HouseSpec {
  int32_t version = kHouseFormatVersion;
  std::string preset;  // "habitat-like", "robothor-like"
  std::string split;   // "train", "val", "test"
  int32_t index = 0;   // house number in its split
  uint64_t seed = 0;   // generator seed (see houseSeed())
  float ceiling_height = 2.6f;
  std::vector<HouseRoom> rooms;
  std::vector<HouseWall> walls;
  std::vector<PlacedItem> items;
  std::vector<SubmeshInstance> submeshes;

  std::string name() const;  // "habitat-like/val/3"
  // Largest instance id in use; ids run 1..maxInstance() without gaps.
  int32_t maxInstance() const;
};

bool operator==(const HouseDoor&, const HouseDoor&);
bool operator==(const HouseRoom&, const HouseRoom&);
bool operator==(const HouseWall&, const HouseWall&);
bool operator==(const PlacedItem&, const PlacedItem&);
bool operator==(const SubmeshInstance&, const SubmeshInstance&);
bool operator==(const HouseSpec&, const HouseSpec&);

// The JSON text of a spec. Deterministic: fixed key order, floats rounded to 0.1 mm (radians
// to 1e-6) and printed in their shortest round-trip form, so equal specs give equal bytes.
std::string houseToJson(const HouseSpec& spec);
// Parses a spec; `where` names the source in errors. Malformed JSON, a missing or mistyped
// field, or an unknown version throws cow::Error(where, "field ...: what is wrong").
HouseSpec houseFromJson(const std::string& text, const std::string& where);

void writeHouse(const std::filesystem::path& path, const HouseSpec& spec);
HouseSpec readHouse(const std::filesystem::path& path);

}  // namespace cow
