// Sweet Home 3D homes as houses: each navigable level of a home (one with a visible floor)
// becomes a house spec that renders, navigates and samples episodes like a generated one.
//
// Axes: the plan's x and y (centimetres, y down the plan) are the house's x and z in metres, and
// elevations above the level's floor its y, so a point (x, y) of Home.xml lands at
// (x / 100, elevation / 100, y / 100). A piece's clockwise plan angle a is the yaw -a about +Y.
//
// What becomes what:
// - walls: straight walls as they are, joined corners closed; a round wall (arcExtent) as
//   straight segments of at most 7.5 degrees; a sloping one (heightAtEnd) keeps its slope.
// - rooms: floor polygons (made counter-clockwise, duplicate corners dropped), their names as
//   room types ("Bedroom #2" -> bedroom), floor and ceiling colours. A room open to the outside
//   (a garden, a balcony with railings: less than 90% of its outline along walls or other
//   rooms) is left out, as an agent would drive off its open edge without seeing it.
// - doors and windows: cut into the walls they stand in (the piece's width, from its elevation
//   to its top; one within 5 cm of the floor is a door and reaches the floor). Window models
//   are placed (their glass is left out when the scene is built). A door between two rooms is a
//   doorway, its model left out (a closed door would bar the way); a door to the outside is
//   placed closed.
// - furniture and lights: by catalogId, else by model path, into the catalogue's items, with
//   their size, elevation, angle, mirroring, model rotation and colours; benchmark categories
//   from the category table, as the generator's. Pieces the catalogue lacks, hidden pieces and
//   tilted ones (pitch or roll, the examples' roof parts) are left out and counted.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "scenes/catalog.hpp"
#include "scenes/categories.hpp"
#include "scenes/house.hpp"
#include "scenes/sh3d_home.hpp"

namespace cow {

// Changes whenever the same home imports into different houses; the built-in sh3d-examples
// benchmark's cache folder names it, so a stale one is never reused.
inline constexpr int32_t kSh3dImportVersion = 1;

struct Sh3dImportOptions {
  std::string preset = "habitat-like";  // category vocabulary and house preset
  std::string split = "val";
  int32_t first_index = 0;  // the first house's index; the next levels take the next ones
  std::string source;       // HouseSpec::source prefix, e.g. the file's name
};

// Where every element of the home went: each wall, room and piece falls in exactly one count.
struct Sh3dImportCounts {
  int32_t walls = 0;          // walls imported
  int32_t wall_segments = 0;  // house walls they became (a round wall gives several)
  int32_t wall_joints = 0;    // zero-length joints, drawn as nothing
  int32_t rooms = 0;
  int32_t floorless_rooms = 0;  // rooms whose floor is hidden or has no area
  int32_t open_air_rooms = 0;   // rooms open to the outside, left out
  int32_t doors = 0;            // doorways between rooms: cut into walls, models not placed
  int32_t closed_doors = 0;     // doors to the outside: cut, their models placed (closed)
  int32_t windows = 0;          // cut into walls; their models placed when the catalogue has them
  int32_t furniture = 0;        // other pieces placed (doors and windows in no wall included)
  int32_t unknown = 0;          // other pieces whose model the catalogue lacks
  int32_t hidden = 0;           // invisible pieces
  int32_t tilted = 0;           // pitched or rolled pieces
  // Elements on levels not imported (hidden levels, levels without a floor).
  int32_t other_level_walls = 0, other_level_rooms = 0, other_level_pieces = 0;
  int32_t openings_in_no_wall = 0;  // of `furniture`: doors and windows no wall holds
  int32_t texture_overrides = 0;    // material textures kept as the model's own
};

struct Sh3dImport {
  std::vector<HouseSpec> houses;      // one per navigable level, by elevation
  std::vector<std::string> levels;    // each house's level name ("" for a home without levels)
  std::vector<std::string> skipped;   // levels left out, with the reason
  std::vector<std::string> unknown;   // "Name (catalogId)" of each unknown piece, sorted
  std::vector<std::string> open_air;  // names of the rooms left out as open to the outside
  Sh3dImportCounts counts;
};

// Throws cow::Error(options.source, ...) for an unknown preset or split, and when the home
// has no level with a visible floor.
Sh3dImport importSh3dHome(const Sh3dHome& home, const Catalog& catalog, const CategoryTable& table,
                          const Sh3dImportOptions& options);

// The room type a Sweet Home 3D room name stands for: living, kitchen, dining, bedroom,
// bathroom, office, hallway, garage, outdoor or "room".
std::string sh3dRoomType(const std::string& name);

// Writes the houses of `imported` (from a home named `stem`) into `dir`: "<stem>.json" for a
// home of one house, else "<stem>_<k>.json" for its k-th; returns the files, in house order.
std::vector<std::filesystem::path> writeImportedHouses(const Sh3dImport& imported,
                                                       const std::string& stem,
                                                       const std::filesystem::path& dir);

// One line of what went where ("3 rooms, 14 walls (19 straight pieces), 2 doorways and 8
// windows cut, 97 pieces placed, 1 unknown piece...").
std::string describeImport(const Sh3dImport& imported);

// The warning naming the pieces the catalogue lacks, "" when there are none ("2 pieces not in
// the catalogue, left out: Chair (nowhere#chair), Lamp").
std::string unknownPiecesWarning(const Sh3dImport& imported);

struct ImportedHome {
  std::string name;  // "Studio"
  Sh3dImport imported;
  std::vector<std::filesystem::path> files;
  double seconds = 0;  // reading, converting and writing it
};

// Imports the example homes of `jar` as the kSh3dExamplesPreset houses (all of them, one house
// per navigable level, split "val" numbered from 0 in file and level order) into `dir`.
std::vector<ImportedHome> writeSh3dExampleHouses(const Catalog& catalog, const CategoryTable& table,
                                                 const std::filesystem::path& jar,
                                                 const std::filesystem::path& dir);

}  // namespace cow
