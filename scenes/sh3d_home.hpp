// A Sweet Home 3D home as its Home.xml describes it, read with pugixml: levels, walls (round and
// sloping ones included), rooms, doors and windows, furniture and lights (out of their groups),
// in the file's own units and axes, before anything is converted into a house. Lengths are
// centimetres, angles radians; the plan's x runs right and its y down the plan (a house's z),
// elevations up. A .sh3d file is a zip whose Home.xml member is that document (written by Sweet
// Home 3D 5.3 and later); the application's example homes are such documents inside its jar.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/math.hpp"

namespace cow {

struct Sh3dLevel {
  std::string id, name;
  float elevation_cm = 0;
  float height_cm = 0;  // from the level's floor to the next one's
  float floor_thickness_cm = 0;
  int32_t elevation_index = 0;  // orders levels of one elevation
  bool viewable = true;
};

struct Sh3dWall {
  std::string id;
  std::string level;  // Sh3dLevel::id; "" in a home without levels
  Vec2f start, end;   // cm
  float thickness_cm = 0;
  float height_cm = 0;         // at the start; the home's wall height when the wall has none
  float height_at_end_cm = 0;  // a sloping wall's; its height_cm when the wall has none
  // A round wall: the angle of the arc from start to end (signed, radians); 0 when straight.
  float arc_extent = 0;
  std::string wall_at_start, wall_at_end;  // the walls joined at each end; "" for none
  // Each side's colour (ARGB): left and right of the way from start to end, on the plan.
  std::optional<uint32_t> left_color, right_color;
  // Start and end at one point: a joint between the two walls it joins, which Sweet Home 3D
  // draws as nothing (the example homes have one). Counted, and left out of a house.
  bool zeroLength() const { return start.x == end.x && start.y == end.y; }
};

struct Sh3dRoom {
  std::string level;
  std::string name;
  std::vector<Vec2f> points;  // the floor polygon, cm, as drawn
  bool floor_visible = true;
  bool ceiling_visible = true;
  std::optional<uint32_t> floor_color, ceiling_color;  // ARGB
};

struct Sh3dMaterial {
  std::string name;
  std::optional<uint32_t> color;  // ARGB
  std::string texture;            // the texture's image name; "" for none
};

// A piece of furniture, a light or a door or window, wherever it was grouped.
struct Sh3dPiece {
  enum class Kind { kFurniture, kLight, kDoorOrWindow };
  Kind kind = Kind::kFurniture;
  std::string level;
  std::string catalog_id;  // "eTeks#armchair"; "" when the piece names none
  std::string name;
  std::string model;          // the model's path in the file (or the jar for the examples)
  std::string group;          // the enclosing groups' names, outermost first, '/'-separated
  Vec2f position;             // its centre on the plan, cm
  float elevation_cm = 0;     // its bottom above its level's floor
  float angle = 0;            // radians, clockwise on the plan
  float pitch = 0, roll = 0;  // radians: a piece tilted about its width or depth axis
  float width_cm = 0, depth_cm = 0, height_cm = 0;
  bool model_mirrored = false;
  bool visible = true;
  // How the model was turned to stand up (row-major 3x3), identity when the file has none.
  std::array<float, 9> model_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::optional<uint32_t> color;  // ARGB, the whole piece's colour
  std::vector<Sh3dMaterial> materials;
};

struct Sh3dHome {
  std::string name;
  float wall_height_cm = 250;  // the home's default
  std::vector<Sh3dLevel> levels;
  std::vector<Sh3dWall> walls;
  std::vector<Sh3dRoom> rooms;
  std::vector<Sh3dPiece> pieces;  // in document order, groups flattened
  int32_t groups = 0;             // furniture groups met
};

// Parses a Home.xml document. `where` names it in errors: cow::Error(where, ...) for text that
// is not XML, a root element other than <home>, and for an element that cannot be a home's,
// naming the element ("wall 'wall3'", "pieceOfFurniture 'Armchair' (#12)") and what is wrong:
// a missing or non-numeric coordinate, a wall of zero length that is not a joint between two
// walls (Sh3dWall::zeroLength), a room with fewer than 3 points,
// a piece whose width, depth or height is not a positive number (NaN included).
Sh3dHome parseSh3dHome(std::string_view xml, const std::string& where);

// A .sh3d file (a zip holding Home.xml) or a Home.xml itself, by its content. cow::Error naming
// the file when it is missing, a truncated or corrupt zip, a .sh3d without Home.xml, or any
// error of parseSh3dHome.
Sh3dHome readSh3dHome(const std::filesystem::path& path);

// The example homes inside sweethome3d.jar: their member names, sorted
// ("com/eteks/sweethome3d/io/resources/examples/Studio.xml"...).
std::vector<std::string> sh3dExampleHomes(const std::filesystem::path& jar);

}  // namespace cow
