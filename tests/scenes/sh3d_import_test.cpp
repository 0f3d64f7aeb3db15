// Tests of Sweet Home 3D homes as houses (scenes/sh3d_import.hpp), on the 9 example homes of
// the application's jar: every element accounted for against the raw XML, coordinates as the
// XML gives them, the round wall on its circle, and the navigable area against the floors less
// what stands on them, measured on a grid of its own.
#include "scenes/sh3d_import.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "engine/error.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/polygon.hpp"
#include "scenes/scene_builder.hpp"
#include "scenes/zip_archive.hpp"
#include "tests/scenes/sh3d_examples.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

struct Fixture {
  Catalog catalog = testing::testCatalog();
  CategoryTable table = CategoryTable::load();
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

using testing::elements;
using testing::exampleXml;

Sh3dImport importXml(const std::string& xml, const std::string& name) {
  Sh3dImportOptions options;
  options.source = name + ".xml";
  return importSh3dHome(parseSh3dHome(xml, name), fixture().catalog, fixture().table, options);
}

std::vector<std::string> exampleNames() {
  std::vector<std::string> names;
  for (const std::string& member : sh3dExampleHomes(defaultApplicationJar()))
    names.push_back(std::filesystem::path(member).stem().string());
  return names;
}

TEST(Sh3dImport, EveryElementOfEveryExampleHomeIsAccountedFor) {
  const std::vector<std::string> names = exampleNames();
  ASSERT_EQ(names.size(), 9u);
  size_t houses = 0;
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const std::string xml = exampleXml(name);
    const Sh3dImport imported = importXml(xml, name);
    const Sh3dImportCounts& c = imported.counts;
    EXPECT_EQ(static_cast<size_t>(c.walls + c.wall_joints + c.other_level_walls),
              elements(xml, "wall"));
    EXPECT_EQ(
        static_cast<size_t>(c.rooms + c.floorless_rooms + c.open_air_rooms + c.other_level_rooms),
        elements(xml, "room"));
    EXPECT_EQ(imported.open_air.size(), static_cast<size_t>(c.open_air_rooms));
    const size_t pieces =
        elements(xml, "pieceOfFurniture") + elements(xml, "light") + elements(xml, "doorOrWindow");
    EXPECT_EQ(static_cast<size_t>(c.doors + c.closed_doors + c.windows + c.furniture + c.unknown +
                                  c.hidden + c.tilted + c.other_level_pieces),
              pieces);
    // Every piece's catalogId is in the catalogue, and every door and window stands in a wall.
    EXPECT_EQ(c.unknown, 0);
    EXPECT_TRUE(imported.unknown.empty());
    EXPECT_EQ(c.openings_in_no_wall, 0);
    EXPECT_GT(c.doors, 0);
    EXPECT_GT(c.closed_doors, 0);  // every home has an entrance
    // The houses hold what the counts say.
    size_t rooms = 0, walls = 0, items = 0, openings = 0;
    for (const HouseSpec& h : imported.houses) {
      rooms += h.rooms.size();
      walls += h.walls.size();
      items += h.items.size();
      for (const HouseWall& w : h.walls) openings += w.doors.size();
      EXPECT_EQ(houseFromJson(houseToJson(h), name), h);
      // Every model is in the catalogue, and every instance that should have triangles has.
      const Scene scene = buildScene(h, fixture().catalog);
      EXPECT_GT(scene.mesh.triangles.size(), 1000u);
      for (const PlacedItem& p : h.items)
        EXPECT_FALSE(scene.instances[p.instance - 1].bounds.empty()) << p.item_id;
    }
    EXPECT_EQ(rooms, static_cast<size_t>(c.rooms));
    EXPECT_EQ(walls, static_cast<size_t>(c.wall_segments));
    EXPECT_EQ(items, static_cast<size_t>(c.closed_doors + c.windows + c.furniture));
    // Each door and window cuts at least one wall (a wide one on a round wall, several pieces).
    EXPECT_GE(openings, static_cast<size_t>(c.doors + c.closed_doors + c.windows) / 2);
    houses += imported.houses.size();
  }
  // Two homes have a basement or a second floor of their own.
  EXPECT_EQ(houses, 11u);
}

// Studio's first wall, its entrance door and a window, where Home.xml puts them (cm -> m,
// plan y -> house z), the wall's ends reaching over the walls it joins.
TEST(Sh3dImport, StudioLandsWhereItsXmlSays) {
  const Sh3dImport imported = importXml(exampleXml("Studio"), "Studio");
  ASSERT_EQ(imported.houses.size(), 1u);
  const HouseSpec& h = imported.houses[0];
  EXPECT_EQ(h.source, "Studio.xml");
  EXPECT_FLOAT_EQ(h.ceiling_height, 2.5f);
  // wall0: (2.8, -2.9999847) -> (410.5, -3.0), 26 cm thick, 250 cm high, joined at right
  // angles to wall11 (16 cm thick) at its start and wall1 (26 cm) at its end: 8 and 13 cm
  // longer.
  const HouseWall* wall0 = nullptr;
  for (const HouseWall& w : h.walls)
    if (std::abs(w.a.y + 0.03f) < 1e-3f && std::abs(w.b.y + 0.03f) < 1e-3f &&
        std::abs(w.b.x - 4.235f) < 1e-3f)
      wall0 = &w;
  ASSERT_NE(wall0, nullptr);
  EXPECT_NEAR(wall0->a.x, 0.028f - 0.08f, 1e-4f);
  EXPECT_FLOAT_EQ(wall0->thickness, 0.26f);
  EXPECT_FLOAT_EQ(wall0->height, 2.5f);
  EXPECT_FALSE(wall0->height_b.has_value());

  // The door eTeks#door at (219.50009, 296.3578), angle pi/2 (its width along the plan's y),
  // 92.5 wide, 208.5 high, stands 2.5 cm off the middle of wall4 (x = 222, 7.5 cm thick): an
  // opening from the floor centred on the door's place along that wall.
  bool door_found = false;
  for (const HouseWall& w : h.walls) {
    const Vec2f u = (w.b - w.a) * (1.0f / length(w.b - w.a));
    for (const HouseDoor& d : w.doors) {
      const Vec2f centre = w.a + u * d.offset;
      if (length(centre - Vec2f{2.2200005f, 2.963578f}) > 0.001f) continue;
      EXPECT_FLOAT_EQ(w.thickness, 0.075f);
      door_found = true;
      EXPECT_NEAR(std::abs(u.y), 1, 1e-4f);
      EXPECT_NEAR(d.width, 0.925f, 2e-4f);
      EXPECT_NEAR(d.height, 2.085f, 2e-4f);
      EXPECT_EQ(d.sill, 0);
    }
  }
  EXPECT_TRUE(door_found);
  EXPECT_EQ(imported.counts.doors, 1);
  EXPECT_EQ(imported.counts.closed_doors, 1);

  // Every piece placed where its XML says: x, elevation, y in metres, yaw = -angle.
  const Sh3dHome home = parseSh3dHome(exampleXml("Studio"), "Studio");
  size_t checked = 0;
  for (const Sh3dPiece& piece : home.pieces) {
    const PlacedItem* match = nullptr;
    for (const PlacedItem& p : h.items)
      if (p.item_id == piece.catalog_id &&
          std::abs(p.position.x - piece.position.x / 100) < 1e-4f &&
          std::abs(p.position.z - piece.position.y / 100) < 1e-4f)
        match = &p;
    // The one doorway (the hall's) has no model; the front door is placed, closed.
    const bool doorway = piece.catalog_id == "eTeks#door";
    ASSERT_EQ(match == nullptr, doorway) << piece.name;
    if (doorway) continue;
    EXPECT_NEAR(match->position.y, piece.elevation_cm / 100, 1e-4f) << piece.name;
    EXPECT_NEAR(std::remainder(match->yaw + piece.angle, 2 * std::numbers::pi), 0, 1e-5f)
        << piece.name;
    EXPECT_NEAR(match->size.x, piece.width_cm / 100, 1e-4f) << piece.name;
    EXPECT_NEAR(match->size.y, piece.height_cm / 100, 1e-4f) << piece.name;
    EXPECT_NEAR(match->size.z, piece.depth_cm / 100, 1e-4f) << piece.name;
    EXPECT_EQ(match->mirrored, piece.model_mirrored) << piece.name;
    ++checked;
  }
  EXPECT_EQ(checked, h.items.size());
  // A chair at (167.16, 162.24) with angle 0 faces +z, where its table is; the other,
  // angle 1.8326, faces -x, towards the same table.
  const auto chairs = [&] {
    std::vector<const PlacedItem*> out;
    for (const PlacedItem& p : h.items)
      if (p.item_id == "eTeks#chair") out.push_back(&p);
    return out;
  }();
  ASSERT_EQ(chairs.size(), 2u);
  const PlacedItem* table = nullptr;
  for (const PlacedItem& p : h.items)
    if (p.item_id == "eTeks#squareTable" && p.position.x < 3) table = &p;
  ASSERT_NE(table, nullptr);
  for (const PlacedItem* chair : chairs) {
    const Vec2f front = {std::sin(chair->yaw), std::cos(chair->yaw)};
    const Vec2f to_table = {table->position.x - chair->position.x,
                            table->position.z - chair->position.z};
    EXPECT_GT(dot(front, to_table) / length(to_table), 0.5f) << chair->yaw;
  }
}

// wall7 of the round-wall apartment: from (649.76215, 919.45013) to (4.1, 1041.9019), 22 cm
// thick, arcExtent 0.6981317 (40 degrees). Its pieces follow the circle through both ends,
// bulging to the left of the way from start to end on the plan.
TEST(Sh3dImport, RoundWallFollowsItsArc) {
  const Sh3dImport imported =
      importXml(exampleXml("1BedroomApartmentWithRoundWall"), "1BedroomApartmentWithRoundWall");
  const HouseSpec& h = imported.houses.at(0);
  const double sx = 6.4976215, sy = 9.1945013, ex = 0.041, ey = 10.419019, extent = 0.6981317;
  const double cx = ex - sx, cy = ey - sy, len = std::hypot(cx, cy);
  const double lx = cy / len, ly = -cx / len;  // the chord's left
  const double radius = len / (2 * std::sin(extent / 2));
  const double ox = (sx + ex) / 2 - lx * radius * std::cos(extent / 2),
               oy = (sy + ey) / 2 - ly * radius * std::cos(extent / 2);
  const int segments = static_cast<int>(std::ceil(extent / (std::numbers::pi / 24)));
  ASSERT_EQ(segments, 6);
  std::vector<const HouseWall*> arc;
  for (const HouseWall& w : h.walls) {
    const double ma = std::hypot(w.a.x - ox, w.a.y - oy), mb = std::hypot(w.b.x - ox, w.b.y - oy);
    if (std::abs(ma - radius) < 0.1 && std::abs(mb - radius) < 0.1) arc.push_back(&w);
  }
  ASSERT_EQ(arc.size(), static_cast<size_t>(segments));
  for (const HouseWall* w : arc) {
    EXPECT_FLOAT_EQ(w->thickness, 0.22f);
    // A chord of the circle: its middle at r cos(step / 2), on the bulging side.
    const double mx = (w->a.x + w->b.x) / 2, my = (w->a.y + w->b.y) / 2;
    EXPECT_NEAR(std::hypot(mx - ox, my - oy), radius * std::cos(extent / segments / 2), 0.002);
    EXPECT_GT((mx - (sx + ex) / 2) * lx + (my - (sy + ey) / 2) * ly, 0);
  }
}

// Recast's navigable area (no erosion, no island dropped) against a 2 cm grid of the floors
// less the footprints of walls and of everything standing lower than the agent's height.
TEST(Sh3dImport, NavigableAreaIsTheFloorsLessWhatStandsOnThem) {
  NavMeshParams params;
  params.agent_radius = 0;
  params.min_island_area = 0;
  for (const std::string& name : exampleNames()) {
    const Sh3dImport imported = importXml(exampleXml(name), name);
    for (const HouseSpec& h : imported.houses) {
      SCOPED_TRACE(h.source);
      const Scene scene = buildScene(h, fixture().catalog);
      const NavMesh navmesh = NavMesh::build(scene, params);
      Vec2f lo{1e9f, 1e9f}, hi{-1e9f, -1e9f};
      for (const HouseRoom& r : h.rooms)
        for (Vec2f p : r.polygon) {
          lo = {std::min(lo.x, p.x), std::min(lo.y, p.y)};
          hi = {std::max(hi.x, p.x), std::max(hi.y, p.y)};
        }
      const auto in_box = [](Vec2f p, Vec2f centre, Vec2f axis, float half_length,
                             float half_width) {
        const Vec2f d = p - centre;
        return std::abs(dot(d, axis)) <= half_length &&
               std::abs(d.x * axis.y - d.y * axis.x) <= half_width;
      };
      constexpr float kCell = 0.02f;
      int64_t free_cells = 0, floor_cells = 0;
      for (float z = lo.y + kCell / 2; z < hi.y; z += kCell)
        for (float x = lo.x + kCell / 2; x < hi.x; x += kCell) {
          const Vec2f p{x, z};
          bool floor = false;
          for (const HouseRoom& r : h.rooms) floor |= pointInPolygon(r.polygon, p);
          if (!floor) continue;
          ++floor_cells;
          bool blocked = false;
          for (const HouseWall& w : h.walls) {
            if (blocked) break;
            const float len = length(w.b - w.a);
            blocked =
                in_box(p, (w.a + w.b) * 0.5f, (w.b - w.a) * (1.0f / len), len / 2, w.thickness / 2);
          }
          for (const PlacedItem& it : h.items) {
            if (blocked) break;
            const bool low =
                it.position.y < params.agent_height && it.position.y + it.size.y > params.max_climb;
            // Front faces (sin yaw, cos yaw): the width runs along (cos yaw, -sin yaw).
            blocked =
                low && in_box(p, {it.position.x, it.position.z},
                              {std::cos(it.yaw), -std::sin(it.yaw)}, it.size.x / 2, it.size.z / 2);
          }
          free_cells += blocked ? 0 : 1;
        }
      const double expected = static_cast<double>(free_cells) * kCell * kCell;
      const double floors = static_cast<double>(floor_cells) * kCell * kCell;
      std::printf("%-50s floors %6.1f m2, less footprints %6.1f, navmesh %6.1f (%+.1f%%)\n",
                  h.source.c_str(), floors, expected, navmesh.navigableArea(),
                  100 * (navmesh.navigableArea() / expected - 1));
      EXPECT_NEAR(navmesh.navigableArea(), expected, 0.1 * expected);
    }
  }
}

TEST(Sh3dImport, UnknownPiecesAreListedAndLeftOut) {
  const Sh3dImport imported = importXml(testing::studioWithAnUnknownChair(), "Studio");
  EXPECT_EQ(imported.counts.unknown, 1);
  ASSERT_EQ(imported.unknown.size(), 1u);
  EXPECT_EQ(imported.unknown[0], "Chair (nowhere#stool)");
  const Sh3dImport whole = importXml(exampleXml("Studio"), "Studio");
  EXPECT_EQ(imported.houses[0].items.size() + 1, whole.houses[0].items.size());
  EXPECT_NE(describeImport(imported).find("1 unknown piece"), std::string::npos)
      << describeImport(imported);
  EXPECT_EQ(unknownPiecesWarning(imported),
            "1 piece not in the catalogue, left out: Chair (nowhere#stool)");
  EXPECT_EQ(unknownPiecesWarning(whole), "");
}

// A piece with no catalogId is found by its model's path in a catalogue.
TEST(Sh3dImport, PiecesWithoutACatalogIdAreFoundByTheirModel) {
  const CatalogItem* chair = fixture().catalog.find("eTeks#chair");
  ASSERT_NE(chair, nullptr);
  const std::string room =
      "<room name='Office'><point x='0' y='0'/><point x='300' y='0'/><point x='300' y='300'/>"
      "<point x='0' y='300'/></room>";
  const std::string walls =
      "<wall id='a' xStart='0' yStart='0' xEnd='300' yEnd='0' thickness='10'/>"
      "<wall id='b' xStart='300' yStart='0' xEnd='300' yEnd='300' thickness='10'/>"
      "<wall id='c' xStart='300' yStart='300' xEnd='0' yEnd='300' thickness='10'/>"
      "<wall id='d' xStart='0' yStart='300' xEnd='0' yEnd='0' thickness='10'/>";
  const std::string seat = "<pieceOfFurniture name='Seat' model='/" + chair->model +
                           "' x='150' y='150' width='40' depth='42' height='90'/>";
  const std::string xml = "<home wallHeight='250'>" + walls + room + seat + "</home>";
  const Sh3dImport imported = importXml(xml, "seat");
  ASSERT_EQ(imported.houses[0].items.size(), 1u);
  EXPECT_EQ(imported.houses[0].items[0].item_id, "eTeks#chair");
  EXPECT_EQ(imported.houses[0].items[0].category, "chair");
  EXPECT_EQ(imported.houses[0].rooms[0].type, "office");
  EXPECT_EQ(imported.houses[0].items[0].room, 0);
  EXPECT_EQ(imported.counts.open_air_rooms, 0);

  // Without two of its walls the room is open to the outside: no house is left.
  const std::string open = "<home wallHeight='250'>" + walls.substr(0, walls.find("<wall id='c'")) +
                           room + seat + "</home>";
  try {
    importXml(open, "open");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(),
                 "open.xml: no level of the home has a room with a visible floor inside its walls");
  }
}

TEST(Sh3dImport, AHomeWithNoFloorIsAnError) {
  const std::string xml =
      "<home><wall id='w' xStart='0' yStart='0' xEnd='100' yEnd='0' thickness='10'/></home>";
  try {
    importXml(xml, "bare");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(),
                 "bare.xml: no level of the home has a room with a visible floor inside its walls");
  }
  Sh3dImportOptions options;
  options.preset = "mp3d-like";
  EXPECT_THROW(importSh3dHome(parseSh3dHome(exampleXml("Studio"), "Studio"), fixture().catalog,
                              fixture().table, options),
               Error);
}

TEST(Sh3dImport, RoomNamesGiveRoomTypes) {
  EXPECT_EQ(sh3dRoomType("Living room"), "living");
  EXPECT_EQ(sh3dRoomType("Dining room and kitchen"), "kitchen");
  EXPECT_EQ(sh3dRoomType("Bedroom #2"), "bedroom");
  EXPECT_EQ(sh3dRoomType("Bedrom #3"), "bedroom");
  EXPECT_EQ(sh3dRoomType("Bathroom"), "bathroom");
  EXPECT_EQ(sh3dRoomType("2nd floor corridor"), "hallway");
  EXPECT_EQ(sh3dRoomType("Terrace"), "outdoor");
  EXPECT_EQ(sh3dRoomType("Garage"), "garage");
  EXPECT_EQ(sh3dRoomType("Dressing"), "room");
  EXPECT_EQ(sh3dRoomType(""), "room");
}

}  // namespace
}  // namespace cow
