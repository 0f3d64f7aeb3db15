#include "scenes/sh3d_home.hpp"

#include <gtest/gtest.h>
#include <zip.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "engine/error.hpp"
#include "scenes/catalog.hpp"
#include "scenes/zip_archive.hpp"
#include "tests/scenes/sh3d_examples.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

using testing::elements;
using testing::exampleXml;
using testing::occurrences;

TEST(Sh3dHome, EveryExampleHomeIsReadWhole) {
  const std::vector<std::string> homes = sh3dExampleHomes(defaultApplicationJar());
  ASSERT_EQ(homes.size(), 9u);
  const ZipArchive jar(defaultApplicationJar());
  for (const std::string& member : homes) {
    const std::string xml = *jar.read(member);
    const Sh3dHome home = parseSh3dHome(xml, member);
    EXPECT_EQ(home.walls.size(), elements(xml, "wall")) << member;
    EXPECT_EQ(home.rooms.size(), elements(xml, "room")) << member;
    EXPECT_EQ(home.levels.size(), elements(xml, "level")) << member;
    EXPECT_EQ(static_cast<size_t>(home.groups), elements(xml, "furnitureGroup")) << member;
    size_t doors = 0, lights = 0, furniture = 0;
    for (const Sh3dPiece& p : home.pieces) {
      doors += p.kind == Sh3dPiece::Kind::kDoorOrWindow;
      lights += p.kind == Sh3dPiece::Kind::kLight;
      furniture += p.kind == Sh3dPiece::Kind::kFurniture;
      EXPECT_GT(p.width_cm, 0) << member << " " << p.name;
      EXPECT_FALSE(p.model.empty()) << member << " " << p.name;
    }
    EXPECT_EQ(doors, elements(xml, "doorOrWindow")) << member;
    EXPECT_EQ(lights, elements(xml, "light")) << member;
    EXPECT_EQ(furniture, elements(xml, "pieceOfFurniture")) << member;
    EXPECT_GT(home.walls.size(), 10u) << member;
    for (const Sh3dWall& w : home.walls) {
      if (w.zeroLength()) {
        EXPECT_FALSE(w.wall_at_start.empty() || w.wall_at_end.empty()) << w.id;
      }
    }
    EXPECT_GT(doors, 3u) << member;
    // Round walls are read as arcs.
    size_t round = 0;
    for (const Sh3dWall& w : home.walls) round += w.arc_extent != 0;
    EXPECT_EQ(round, occurrences(xml, "arcExtent='")) << member;
  }
}

TEST(Sh3dHome, StudioWallsAndDoorsAreWhereTheFileSays) {
  const Sh3dHome home = parseSh3dHome(exampleXml("Studio"), "Studio.xml");
  EXPECT_EQ(home.name, "Studio.sh3d");
  EXPECT_EQ(home.wall_height_cm, 250.0f);
  EXPECT_TRUE(home.levels.empty());
  ASSERT_FALSE(home.walls.empty());
  // <wall id='wall0' ... xStart='2.8' yStart='-2.9999847' xEnd='410.5' yEnd='-3.0'
  //  height='250.0' thickness='26.0'>
  const Sh3dWall& w = home.walls[0];
  EXPECT_EQ(w.id, "wall0");
  EXPECT_FLOAT_EQ(w.start.x, 2.8f);
  EXPECT_FLOAT_EQ(w.start.y, -2.9999847f);
  EXPECT_FLOAT_EQ(w.end.x, 410.5f);
  EXPECT_FLOAT_EQ(w.end.y, -3.0f);
  EXPECT_FLOAT_EQ(w.thickness_cm, 26.0f);
  EXPECT_FLOAT_EQ(w.height_at_end_cm, 250.0f);  // no heightAtEnd: not sloping
  EXPECT_EQ(w.arc_extent, 0.0f);
  // <doorOrWindow catalogId='eTeks#door' ... x='219.50009' y='296.3578' angle='1.5707965'
  //  width='92.5' depth='14.500751' height='208.5'>
  const auto door = std::find_if(home.pieces.begin(), home.pieces.end(),
                                 [](const Sh3dPiece& p) { return p.catalog_id == "eTeks#door"; });
  ASSERT_NE(door, home.pieces.end());
  EXPECT_EQ(door->kind, Sh3dPiece::Kind::kDoorOrWindow);
  EXPECT_FLOAT_EQ(door->position.x, 219.50009f);
  EXPECT_FLOAT_EQ(door->position.y, 296.3578f);
  EXPECT_FLOAT_EQ(door->angle, 1.5707965f);
  EXPECT_FLOAT_EQ(door->width_cm, 92.5f);
  EXPECT_FLOAT_EQ(door->height_cm, 208.5f);
  EXPECT_EQ(door->elevation_cm, 0.0f);
}

TEST(Sh3dHome, LevelsGroupsAndPieceDetails) {
  const Sh3dHome house = parseSh3dHome(exampleXml("2BedroomHouseWithBasement"), "basement");
  ASSERT_EQ(house.levels.size(), 3u);
  EXPECT_EQ(house.levels[0].name, "Basement");
  EXPECT_FLOAT_EQ(house.levels[0].elevation_cm, -150.0f);
  EXPECT_FLOAT_EQ(house.levels[1].elevation_cm, 112.0f);
  EXPECT_FLOAT_EQ(house.levels[1].floor_thickness_cm, 12.0f);
  for (const Sh3dWall& w : house.walls) EXPECT_FALSE(w.level.empty()) << w.id;
  size_t sloping = 0;
  for (const Sh3dWall& w : house.walls) sloping += w.height_at_end_cm != w.height_cm;
  EXPECT_GT(sloping, 0u);

  const Sh3dHome flat = parseSh3dHome(exampleXml("2BedroomApartment"), "2BedroomApartment");
  // <furnitureGroup name='Bed' ...><pieceOfFurniture catalogId='eTeks#bed' ...
  const auto bed = std::find_if(flat.pieces.begin(), flat.pieces.end(),
                                [](const Sh3dPiece& p) { return p.catalog_id == "eTeks#bed"; });
  ASSERT_NE(bed, flat.pieces.end());
  EXPECT_EQ(bed->group, "Bed");
  EXPECT_FLOAT_EQ(bed->angle, 4.712389f);
  size_t mirrored = 0, turned = 0;
  for (const Sh3dPiece& p : flat.pieces) {
    mirrored += p.model_mirrored;
    turned += p.model_rotation != std::array<float, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1};
  }
  const std::string xml = exampleXml("2BedroomApartment");
  EXPECT_EQ(mirrored, occurrences(xml, "modelMirrored='true'"));
  EXPECT_EQ(turned, occurrences(xml, "modelRotation='"));
  EXPECT_GT(turned, 0u);
}

// A zip holding one member, as Sweet Home 3D writes a .sh3d.
void writeZip(const fs::path& path, const std::string& member, const std::string& bytes) {
  int code = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &code);
  ASSERT_NE(z, nullptr);
  zip_source_t* src = zip_source_buffer(z, bytes.data(), bytes.size(), 0);
  ASSERT_GE(zip_file_add(z, member.c_str(), src, ZIP_FL_OVERWRITE), 0);
  ASSERT_EQ(zip_close(z), 0);
}

std::string parseError(const std::string& xml) {
  try {
    parseSh3dHome(xml, "Home.xml");
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST(Sh3dHome, BadDocumentsNameTheElementAndTheFault) {
  const std::string wall =
      "<wall id='wall3' xStart='0' yStart='0' xEnd='100' yEnd='0' thickness='10'/>";
  const std::string piece =
      "<pieceOfFurniture name='Chair' model='chair.obj' x='1' y='2' width='40' depth='40' "
      "height='90'/>";
  EXPECT_EQ(parseError("<home>" + wall + piece + "</home>"), "no error");
  EXPECT_NE(parseError("<home><wall").find("Home.xml: not XML"), std::string::npos);
  EXPECT_NE(
      parseError("<catalog/>").find("not a Sweet Home 3D home (the root element is <catalog>"),
      std::string::npos);
  std::string zero = wall;
  zero.replace(zero.find("xEnd='100'"), 10, "xEnd='0'");
  EXPECT_NE(parseError("<home>" + zero + "</home>").find("wall 'wall3': zero length"),
            std::string::npos);
  // ...unless it joins two walls (2BedroomApartmentWithBowWindow's wall36 does): kept, marked.
  std::string joint = zero;
  joint.replace(joint.find("xStart"), 0, "wallAtStart='a' wallAtEnd='b' ");
  const std::string joined = "<home>" + wall + joint + "</home>";
  EXPECT_EQ(parseError(joined), "no error");
  EXPECT_TRUE(parseSh3dHome(joined, "Home.xml").walls[1].zeroLength());
  std::string nan = piece;
  nan.replace(nan.find("width='40'"), 10, "width='NaN'");
  EXPECT_NE(parseError("<home>" + nan + "</home>")
                .find("pieceOfFurniture 'Chair' (#1): width 'NaN' is not a finite number"),
            std::string::npos)
      << parseError("<home>" + nan + "</home>");
  std::string flat = piece;
  flat.replace(flat.find("depth='40'"), 10, "depth='0'");
  EXPECT_NE(parseError("<home>" + flat + "</home>").find("depth must be positive"),
            std::string::npos);
  EXPECT_NE(parseError("<home><room name='Hall'><point x='0' y='0'/><point x='1' y='0'/></room>"
                       "</home>")
                .find("room 'Hall' (#1): fewer than 3 points (2)"),
            std::string::npos);
  EXPECT_NE(parseError("<home><wall id='w' xStart='0' yStart='0' xEnd='1' thickness='1'/></home>")
                .find("wall 'w': missing yEnd"),
            std::string::npos);
  EXPECT_NE(parseError("<home><level id='l0'/><wall id='w' level='l9' xStart='0' yStart='0' "
                       "xEnd='1' yEnd='0' thickness='1'/></home>")
                .find("wall 'w': unknown level 'l9'"),
            std::string::npos);
  EXPECT_NE(parseError("<home><level id='l0' elevationIndex='99999999999'/></home>")
                .find("level 'l0': elevationIndex '99999999999' is not an integer"),
            std::string::npos);
  std::string turned = piece;
  turned.replace(turned.find("x='1'"), 5, "x='1' modelRotation='1 0 0'");
  EXPECT_NE(parseError("<home>" + turned + "</home>").find("modelRotation must be 9 numbers"),
            std::string::npos);
}

TEST(Sh3dHome, ReadsSh3dZipsAndRefusesBrokenOnes) {
  const testing::TempDir dir;
  const std::string xml =
      "<home name='Tiny' wallHeight='240'><wall id='w' xStart='0' yStart='0' xEnd='300' "
      "yEnd='0' thickness='10'/></home>";
  // A .sh3d as Sweet Home 3D writes it: a zip whose Home.xml is the document.
  const fs::path sh3d = dir.path() / "Tiny.sh3d";
  ASSERT_NO_FATAL_FAILURE(writeZip(sh3d, "Home.xml", xml));
  const Sh3dHome home = readSh3dHome(sh3d);
  EXPECT_EQ(home.name, "Tiny");
  ASSERT_EQ(home.walls.size(), 1u);
  EXPECT_EQ(home.walls[0].height_cm, 240.0f);  // the home's wall height

  // The same document as a plain Home.xml file.
  const fs::path plain = dir.path() / "Home.xml";
  std::ofstream(plain) << xml;
  EXPECT_EQ(readSh3dHome(plain).walls.size(), 1u);

  // Truncated: the central directory is gone.
  const fs::path cut = dir.path() / "Cut.sh3d";
  {
    std::ifstream in(sh3d, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  try {
    readSh3dHome(cut);
    ADD_FAILURE() << "a truncated .sh3d was read";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), cut.string());
  }
  // A zip without Home.xml.
  const fs::path empty = dir.path() / "Old.sh3d";
  ASSERT_NO_FATAL_FAILURE(writeZip(empty, "Home", "x"));
  try {
    readSh3dHome(empty);
    ADD_FAILURE() << "a .sh3d without Home.xml was read";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("holds no Home.xml"), std::string::npos);
  }
  EXPECT_THROW(readSh3dHome(dir.path() / "missing.sh3d"), Error);
}

}  // namespace
}  // namespace cow
