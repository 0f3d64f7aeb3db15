// Tests of the house spec's JSON form (scenes/house.hpp): round trips, deterministic bytes and
// one clear error per malformed document.
#include "scenes/house.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/error.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

namespace fs = std::filesystem;

// One 4 m x 3 m room with a door in its low-z wall, a sofa and the sofa's cushions.
HouseSpec smallHouse() {
  HouseSpec s = testing::oneRoomShell();
  s.index = 7;
  s.seed = 1000007;
  PlacedItem sofa;
  sofa.instance = 7;
  sofa.item_id = "eTeks#sofa2";
  sofa.category = "sofa";
  sofa.role = "sofa";
  sofa.room = 0;
  sofa.position = {2.0f, 0.0f, 2.5123f};
  sofa.yaw = 3.141593f;
  sofa.size = {2.0f, 0.88f, 0.865f};
  s.items.push_back(sofa);
  SubmeshInstance cushions;
  cushions.instance = 8;
  cushions.item_instance = 7;
  cushions.category = "cushion";
  cushions.selector = "og";
  cushions.parts = {"LeftPillow", "RightPillow"};
  s.submeshes.push_back(cushions);
  return s;
}

fs::path tempFile(const std::string& name) {
  return fs::temp_directory_path() / ("cow-house-" + std::to_string(::getpid()) + "-" + name);
}

std::string errorOf(const std::string& text, const std::string& where = "house.json") {
  try {
    houseFromJson(text, where);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// The small house's JSON with one edit applied to the parsed document.
template <class F>
std::string edited(F&& edit) {
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(houseToJson(smallHouse()));
  edit(j);
  return j.dump();
}

TEST(House, WriteThenReadGivesTheSameSpec) {
  const HouseSpec s = smallHouse();
  const fs::path p = tempFile("roundtrip.json");
  writeHouse(p, s);
  const HouseSpec back = readHouse(p);
  EXPECT_EQ(back, s);
  EXPECT_EQ(back.walls[0].doors.size(), 1u);
  EXPECT_FLOAT_EQ(back.items[0].position.z, 2.5123f);
  EXPECT_EQ(back.submeshes[0].parts[1], "RightPillow");
  EXPECT_EQ(back.maxInstance(), 8);
  EXPECT_EQ(back.name(), "habitat-like/val/7");
  fs::remove(p);
}

TEST(House, JsonIsDeterministicAndStable) {
  const std::string a = houseToJson(smallHouse());
  EXPECT_EQ(a, houseToJson(smallHouse()));
  // Reading and writing again changes no byte.
  EXPECT_EQ(houseToJson(houseFromJson(a, "a.json")), a);
  // Fixed formatting: 0.1 mm for metres, 1e-6 for radians.
  EXPECT_NE(a.find("[2.0,0.0,2.5123]"), std::string::npos);
  EXPECT_NE(a.find("\"yaw\": 3.141593"), std::string::npos);
  EXPECT_EQ(a.rfind("{\n \"version\": 1,", 0), 0u);
}

TEST(House, ChangedSpecsCompareUnequal) {
  HouseSpec b = smallHouse();
  b.items[0].yaw = 0;
  EXPECT_FALSE(b == smallHouse());
  HouseSpec c = smallHouse();
  c.walls[0].doors[0].offset = 1.3f;
  EXPECT_FALSE(c == smallHouse());
}

// The fields only imported homes set survive the file, and a house without them writes none.
TEST(House, ImportedHomesFieldsRoundTripAndAreOtherwiseAbsent) {
  const std::string plain = houseToJson(smallHouse());
  for (const char* key : {"source", "floor_color", "ceiling_color", "height_b", "sill", "colors",
                          "mirrored", "model_rotation", "\"color\"", "materials"})
    EXPECT_EQ(plain.find(key), std::string::npos) << key;
  HouseSpec s = smallHouse();
  s.source = "Studio.xml, level 'Level 0'";
  s.rooms[0].floor_color = Vec3f{0.25f, 0.5f, 1};
  s.rooms[0].ceiling_color = Vec3f{1, 1, 1};
  s.walls[1].height_b = 1.5f;
  s.walls[1].doors.push_back({1.5f, 1.0f, 2.1f, 0.9f});
  s.walls[1].colors[1] = Vec3f{0.5f, 0.25f, 0};
  s.items[0].mirrored = true;
  s.items[0].model_rotation = std::array<float, 9>{1, 0, 0, 0, 0, 1, 0, -1, 0};
  s.items[0].color = Vec3f{0, 0.5f, 0};
  s.items[0].materials.push_back({"leg", {0.5f, 0.5f, 0.5f}});
  const std::string text = houseToJson(s);
  const HouseSpec back = houseFromJson(text, "imported.json");
  EXPECT_EQ(back, s);
  EXPECT_FLOAT_EQ(*back.walls[1].height_b, 1.5f);
  EXPECT_FLOAT_EQ(back.walls[1].doors[0].sill, 0.9f);
  EXPECT_FALSE(back.walls[1].colors[0].has_value());
  EXPECT_EQ(houseToJson(back), text);
  // Each differs from the plain house.
  HouseSpec d = s;
  d.items[0].mirrored = false;
  EXPECT_FALSE(d == s);
  d = s;
  d.walls[1].doors[0].sill = 0.8f;
  EXPECT_FALSE(d == s);

  const std::string grey = edited([](auto& j) { j["rooms"][0]["floor_color"] = {0.5, 1.5, 0}; });
  EXPECT_EQ(errorOf(grey),
            "house.json: field rooms[0].floor_color: expected [r, g, b] with components 0..1");
  const std::string sill = edited([](auto& j) { j["walls"][0]["doors"][0]["sill"] = 2.5; });
  EXPECT_EQ(errorOf(sill), "house.json: field walls[0].doors[0].sill: must be 0..height");
  const std::string sides = edited([](auto& j) { j["walls"][0]["colors"] = {nullptr, "red"}; });
  EXPECT_EQ(errorOf(sides),
            "house.json: field walls[0].colors[1]: expected [r, g, b] 0..1 or null");
  const std::string turn = edited([](auto& j) { j["items"][0]["model_rotation"] = {1, 0, 0}; });
  EXPECT_NE(errorOf(turn).find("items[0].model_rotation"), std::string::npos) << errorOf(turn);
}

TEST(House, MalformedJsonNamesTheFile) {
  const fs::path p = tempFile("broken.json");
  { std::ofstream(p) << "{\"version\": 1, \"rooms\": [ }"; }
  try {
    readHouse(p);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), p.string());
    EXPECT_NE(std::string(e.what()).find("malformed JSON"), std::string::npos) << e.what();
  }
  fs::remove(p);
  EXPECT_THROW(readHouse(tempFile("absent.json")), Error);
}

TEST(House, MissingFieldIsNamed) {
  const std::string text = edited([](auto& j) { j["rooms"][0].erase("type"); });
  EXPECT_EQ(errorOf(text), "house.json: field rooms[0].type: missing");
  const std::string no_items = edited([](auto& j) { j.erase("items"); });
  EXPECT_EQ(errorOf(no_items), "house.json: field items: missing");
  const std::string door = edited([](auto& j) { j["walls"][0]["doors"][0].erase("width"); });
  EXPECT_EQ(errorOf(door), "house.json: field walls[0].doors[0].width: missing");
}

TEST(House, MistypedFieldIsNamed) {
  const std::string text = edited([](auto& j) { j["ceiling_height"] = "high"; });
  EXPECT_EQ(errorOf(text), "house.json: field ceiling_height: expected a number");
  const std::string pos = edited([](auto& j) { j["items"][0]["position"] = {1, 2}; });
  EXPECT_EQ(errorOf(pos), "house.json: field items[0].position: expected 3 finite numbers");
  const std::string inst = edited([](auto& j) { j["items"][0]["instance"] = 7.5; });
  EXPECT_EQ(errorOf(inst), "house.json: field items[0].instance: expected an integer");
  const std::string root = "[1, 2]";
  EXPECT_EQ(errorOf(root), "house.json: field (root): expected an object, got array");
  // Finite doubles beyond float's range are refused, not read as infinities (which the writer
  // could not write back).
  const std::string far_corner = edited([](auto& j) { j["rooms"][0]["polygon"][1][1] = 3.6e55; });
  EXPECT_EQ(errorOf(far_corner), "house.json: field rooms[0].polygon[1]: expected [x, z]");
  const std::string far_wall = edited([](auto& j) { j["walls"][0]["a"][0] = -1e39; });
  EXPECT_EQ(errorOf(far_wall), "house.json: field walls[0].a: expected 2 finite numbers");
}

TEST(House, InconsistentDocumentsAreRejected) {
  const std::string version = edited([](auto& j) { j["version"] = 99; });
  EXPECT_NE(errorOf(version).find("field version: unsupported format version 99"),
            std::string::npos);
  const std::string twice = edited([](auto& j) { j["submeshes"][0]["instance"] = 7; });
  EXPECT_NE(errorOf(twice).find("instance id 7 used twice"), std::string::npos) << errorOf(twice);
  const std::string host = edited([](auto& j) { j["submeshes"][0]["item_instance"] = 3; });
  EXPECT_NE(errorOf(host).find("submeshes[0].item_instance: no placed item 3"), std::string::npos);
  const std::string room = edited([](auto& j) { j["items"][0]["room"] = 4; });
  EXPECT_EQ(errorOf(room), "house.json: field items[0].room: room index out of range");
  const std::string sel = edited([](auto& j) { j["submeshes"][0]["selector"] = "name"; });
  EXPECT_NE(errorOf(sel).find("submeshes[0].selector"), std::string::npos);
}

// Values of the right type that no house can have, once accepted without a word.
TEST(House, OutOfRangeValuesAreRejected) {
  for (const double height : {-1.0, 0.0, 1e38}) {
    const std::string text = edited([&](auto& j) { j["ceiling_height"] = height; });
    EXPECT_EQ(errorOf(text), "house.json: field ceiling_height: must be 2..20 m") << height;
  }
  for (const double side : {0.0, -0.5, 1e9}) {
    const std::string text = edited([&](auto& j) { j["items"][0]["size"][2] = side; });
    EXPECT_EQ(errorOf(text),
              "house.json: field items[0].size: each side must be more than 0 and at most 50 m")
        << side;
  }
  const std::string preset = edited([](auto& j) { j["preset"] = "gibson-like"; });
  EXPECT_EQ(errorOf(preset), "house.json: field preset: unknown preset 'gibson-like'");
  const std::string support = edited([](auto& j) { j["items"][0]["support"] = 9999; });
  EXPECT_EQ(errorOf(support), "house.json: field items[0].support: no other placed item 9999");
  const std::string itself =
      edited([](auto& j) { j["items"][0]["support"] = j["items"][0]["instance"]; });
  EXPECT_NE(errorOf(itself).find("items[0].support: no other placed item"), std::string::npos);
  const std::string category = edited([](auto& j) { j["items"][0]["category"] = "dragon"; });
  EXPECT_EQ(errorOf(category),
            "house.json: field items[0].category: 'dragon' is not a category of the house's "
            "preset");
  const std::string part = edited([](auto& j) { j["submeshes"][0]["category"] = ""; });
  EXPECT_EQ(errorOf(part),
            "house.json: field submeshes[0].category: '' is not a category of the house's preset");
  // An id far beyond the instances there are is refused before anything is sized by it.
  const std::string huge = edited([](auto& j) { j["submeshes"][0]["instance"] = 2147483647; });
  EXPECT_EQ(errorOf(huge),
            "house.json: field submeshes[0].instance: instance id 2147483647 out of range 1..8");
  const std::string overflow = R"({"version": 1e400})";
  EXPECT_EQ(errorOf(overflow), "house.json: malformed JSON: number overflow parsing '1e400'");
}

}  // namespace
}  // namespace cow
