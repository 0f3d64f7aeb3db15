// A house spec: the JSON document that fully describes a house, generated or imported (rooms,
// walls with door and window openings, placed catalog items, sub-mesh and structural
// instances). buildScene() turns it into the same Scene, instance ids and categories every time
// it is reloaded. Fields only imported homes use (colours, sloping walls, window sills, mirrored
// or re-oriented models) are optional and left out of the JSON when unset, so a generated
// house's file is the same as before they existed.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/math.hpp"

namespace cow {

inline constexpr int32_t kHouseFormatVersion = 1;

// A colour as the designer picked it, components 0..1 (used as a material's diffuse colour).
using HouseColor = std::optional<Vec3f>;

struct HouseRoom {
  std::string type;  // "living", "kitchen", "bedroom", "bathroom", "office"...
  // (x, z) metres, counter-clockwise seen from above (+Y), simple; convex for generated houses.
  std::vector<Vec2f> polygon;
  std::string floor_texture;  // Catalog::textures() id, "" for a plain colour
  std::string wall_texture;   // the walls' faces on this room's side
  int32_t floor_instance = 0;
  int32_t ceiling_instance = 0;
  HouseColor floor_color, ceiling_color;  // unset: the default plain colours
};

// An opening through a wall from `sill` (0: the floor, a door) up to `height`.
struct HouseDoor {
  float offset = 0;  // metres from the wall's `a` end to the opening's centre, along the wall
  float width = 0.9f;
  float height = 2.0f;
  float sill = 0;  // metres above the floor; a window's
};

// A straight wall centred on the segment a-b, from the floor up to `height` at `a` and
// `height_b` at `b` (a sloping wall under a roof; unset: level).
struct HouseWall {
  Vec2f a, b;  // (x, z) metres
  float thickness = 0.1f;
  float height = 2.6f;
  std::optional<float> height_b;
  // rooms[0] lies on the side of the normal (-(b-a).z, (b-a).x) (in x, z), rooms[1] on the
  // other side; -1 is outside the house.
  std::array<int32_t, 2> rooms{-1, -1};
  std::vector<HouseDoor> doors;  // ordered by offset, not overlapping
  int32_t instance = 0;
  std::array<HouseColor, 2> colors;  // each side's, facing rooms[0] and rooms[1]
};

// A colour that replaces one material's of a placed model, by the material's name.
struct MaterialColor {
  std::string material;
  Vec3f color;
};

// A catalog item placed in the house. The model (turned first by `model_rotation` when set,
// mirrored across its x = 0 plane when `mirrored`) is fitted to `size`, turned by `yaw` about +Y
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
  bool mirrored = false;
  // Row-major, applied to the catalog's fitted model (v' = M v): an imported piece turned to
  // stand up otherwise than its catalog item. Unset: the catalog's orientation.
  std::optional<std::array<float, 9>> model_rotation;
  HouseColor color;                      // every material's colour, textures dropped
  std::vector<MaterialColor> materials;  // per material, when `color` is unset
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
  // Where an imported house came from ("Studio.xml", "4BedroomHouse.xml, level '1st floor'");
  // "" for a generated one.
  std::string source;

  std::string name() const;  // "habitat-like/val/3"
  // Largest instance id in use; ids run 1..maxInstance() without gaps.
  int32_t maxInstance() const;
};

bool operator==(const HouseDoor&, const HouseDoor&);
bool operator==(const MaterialColor&, const MaterialColor&);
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
