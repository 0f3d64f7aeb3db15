// ObjectNav datasets (habitat-lab's layout, plain and gzip) and the episode sampler in one
// room with stand-in goals, where every expected value follows from the room's geometry.
#include "scenes/episodes.hpp"

#include <zlib.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "engine/error.hpp"
#include "scenes/navmesh.hpp"
#include "scenes/scene_builder.hpp"
#include "tests/support/test_support.hpp"

namespace cow {
namespace {

using testing::TempDir;

const std::string kFixture = std::string(COW_TEST_DATA_DIR) + "/episodes/habitat_objectnav_v1.json";

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

ObjectNavDataset smallDataset() {
  ObjectNavDataset d;
  d.episodes.push_back({"0", "house_a", {1.25f, 0.0f, -2.5f}, 0.3f, "chair", 4.125f});
  d.episodes.push_back({"1", "house_a", {0.1f, 0.05f, 3.7f}, 5.9f, "tv_monitor", 1.75f});
  d.episodes.push_back({"2", "house_b", {-6.0f, 0.0f, 0.33f}, 3.14159f, "chair", 12.5f});
  d.goals_by_category["house_a_chair"] = {
      {4, "chair", {2.0f, 0.45f, 1.0f}, {{1.5f, 0.0f, 1.0f}, {2.0f, 0.0f, 1.8f}}}};
  d.goals_by_category["house_a_tv_monitor"] = {
      {9, "tv_monitor", {0.0f, 1.2f, 0.0f}, {{0.8f, 0, 0}}}};
  d.goals_by_category["house_b_chair"] = {{3, "chair", {-1, 0.4f, -1}, {{-1, 0, -0.2f}}},
                                          {5, "chair", {1, 0.4f, 1}, {{1, 0, 0.1f}}}};
  return d;
}

void expectEqual(const ObjectNavDataset& a, const ObjectNavDataset& b) {
  ASSERT_EQ(a.episodes.size(), b.episodes.size());
  for (size_t i = 0; i < a.episodes.size(); ++i) {
    const ObjectNavEpisode &x = a.episodes[i], &y = b.episodes[i];
    EXPECT_EQ(x.episode_id, y.episode_id);
    EXPECT_EQ(x.scene_id, y.scene_id);
    // Floats are written in their shortest round-trip form: they come back bit for bit.
    EXPECT_EQ(x.start_position.x, y.start_position.x);
    EXPECT_EQ(x.start_position.y, y.start_position.y);
    EXPECT_EQ(x.start_position.z, y.start_position.z);
    // The yaw goes through a quaternion of doubles, and comes back bit for bit too.
    EXPECT_EQ(x.start_yaw, y.start_yaw) << i;
    EXPECT_EQ(x.object_category, y.object_category);
    EXPECT_EQ(x.geodesic_distance, y.geodesic_distance);
  }
  ASSERT_EQ(a.goals_by_category.size(), b.goals_by_category.size());
  for (const auto& [key, goals] : a.goals_by_category) {
    ASSERT_TRUE(b.goals_by_category.count(key)) << key;
    const std::vector<ObjectGoal>& other = b.goals_by_category.at(key);
    ASSERT_EQ(goals.size(), other.size()) << key;
    for (size_t g = 0; g < goals.size(); ++g) {
      EXPECT_EQ(goals[g].object_id, other[g].object_id);
      EXPECT_EQ(goals[g].object_category, other[g].object_category);
      EXPECT_EQ(goals[g].position.x, other[g].position.x);
      EXPECT_EQ(goals[g].position.y, other[g].position.y);
      EXPECT_EQ(goals[g].position.z, other[g].position.z);
      ASSERT_EQ(goals[g].view_points.size(), other[g].view_points.size());
      for (size_t v = 0; v < goals[g].view_points.size(); ++v) {
        EXPECT_EQ(goals[g].view_points[v].x, other[g].view_points[v].x);
        EXPECT_EQ(goals[g].view_points[v].z, other[g].view_points[v].z);
      }
    }
  }
}

// The message of the cow::Error that reading `text` raises, "" when it raises none.
std::string errorOf(const std::string& text) {
  try {
    objectNavDatasetFromJson(text, "broken.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(EpisodeDataset, GoalsKeyUsesTheSceneBasename) {
  EXPECT_EQ(goalsKey("mp3d/2azQ1b91cZZ/2azQ1b91cZZ.glb", "chair"), "2azQ1b91cZZ.glb_chair");
  EXPECT_EQ(goalsKey("habitat-like_val_0003", "tv_monitor"), "habitat-like_val_0003_tv_monitor");
}

TEST(EpisodeDataset, WriteThenReadGivesTheSameDataset) {
  TempDir dir;
  const ObjectNavDataset d = smallDataset();
  writeObjectNavDataset(dir.path() / "d.json", d);
  const ObjectNavDataset back = readObjectNavDataset(dir.path() / "d.json");
  expectEqual(d, back);
  // With no category list given the writer lists the categories used, sorted.
  EXPECT_EQ(back.categories, (std::vector<std::string>{"chair", "tv_monitor"}));
  // Equal datasets, equal bytes.
  writeObjectNavDataset(dir.path() / "again.json", d);
  EXPECT_EQ(readText(dir.path() / "d.json"), readText(dir.path() / "again.json"));
}

// Yaws all around the circle (past pi the quaternion's angle wraps) read back exactly, and a
// dataset read from a file writes the same text again (once a yaw drifted a bit per pass).
TEST(EpisodeDataset, YawsReadBackExactlyAndRewritingIsStable) {
  ObjectNavDataset d = smallDataset();
  d.episodes.resize(1);
  const float largest = std::nextafter(2.0f * kPi, 0.0f);
  std::vector<float> yaws = {0.0f, 1e-30f, kPi, std::nextafter(kPi, 0.0f), largest};
  for (int i = 0; i < 20000; ++i) yaws.push_back(2.0f * kPi * static_cast<float>(i) / 20000.0f);
  for (const float yaw : yaws) {
    d.episodes[0].start_yaw = yaw;
    const ObjectNavDataset back = objectNavDatasetFromJson(objectNavDatasetToJson(d), "d.json");
    ASSERT_EQ(back.episodes[0].start_yaw, yaw);
  }
  const ObjectNavDataset fixture = readObjectNavDataset(kFixture);
  const std::string once = objectNavDatasetToJson(fixture);
  EXPECT_EQ(objectNavDatasetToJson(objectNavDatasetFromJson(once, "once.json")), once);
}

TEST(EpisodeDataset, GzipRoundTrip) {
  TempDir dir;
  const ObjectNavDataset d = smallDataset();
  writeObjectNavDataset(dir.path() / "d.json.gz", d);
  const std::string bytes = readText(dir.path() / "d.json.gz");
  ASSERT_GE(bytes.size(), 2u);
  EXPECT_EQ(static_cast<uint8_t>(bytes[0]), 0x1f);  // gzip magic
  EXPECT_EQ(static_cast<uint8_t>(bytes[1]), 0x8b);
  expectEqual(d, readObjectNavDataset(dir.path() / "d.json.gz"));
  writeObjectNavDataset(dir.path() / "e.json.gz", d);
  EXPECT_EQ(bytes, readText(dir.path() / "e.json.gz"));
  // The compressed file holds exactly the plain file's text.
  writeObjectNavDataset(dir.path() / "d.json", d);
  gzFile file = gzopen((dir.path() / "d.json.gz").c_str(), "rb");
  ASSERT_NE(file, nullptr);
  std::string text(1 << 20, '\0');
  const int n = gzread(file, text.data(), static_cast<unsigned>(text.size()));
  gzclose(file);
  ASSERT_GT(n, 0);
  text.resize(static_cast<size_t>(n));
  EXPECT_EQ(text, readText(dir.path() / "d.json"));
}

TEST(EpisodeDataset, ReadsHabitatLabFixture) {
  const ObjectNavDataset d = readObjectNavDataset(kFixture);
  ASSERT_EQ(d.episodes.size(), 2u);
  const ObjectNavEpisode& e = d.episodes[0];
  EXPECT_EQ(e.episode_id, "0");
  EXPECT_EQ(e.scene_id, "mp3d/2azQ1b91cZZ/2azQ1b91cZZ.glb");
  EXPECT_FLOAT_EQ(e.start_position.x, -7.01452f);
  EXPECT_FLOAT_EQ(e.start_position.y, 0.0720f);
  EXPECT_FLOAT_EQ(e.start_position.z, 2.33401f);
  // (0, sin(a/2), 0, cos(a/2)) with sin = 0.96593, cos = -0.25882: a = 210 degrees.
  EXPECT_NEAR(e.start_yaw, degToRad(210.0f), 1e-4f);
  EXPECT_EQ(e.object_category, "chair");
  EXPECT_FLOAT_EQ(e.geodesic_distance, 6.21043f);
  EXPECT_FLOAT_EQ(d.episodes[1].start_yaw, 0.0f);  // identity rotation
  EXPECT_EQ(d.episodes[1].object_category, "tv_monitor");

  EXPECT_EQ(d.categories, (std::vector<std::string>{"chair", "table", "tv_monitor"}));
  ASSERT_EQ(d.goals_by_category.size(), 2u);
  const std::vector<ObjectGoal>& chairs = d.goals_by_category.at(goalsKey(e.scene_id, "chair"));
  ASSERT_EQ(chairs.size(), 2u);
  EXPECT_EQ(chairs[0].object_id, 12);
  EXPECT_EQ(chairs[0].object_category, "chair");
  EXPECT_FLOAT_EQ(chairs[0].position.y, 0.83468f);
  ASSERT_EQ(chairs[0].view_points.size(), 2u);
  EXPECT_FLOAT_EQ(chairs[0].view_points[1].x, -2.65f);
  EXPECT_FLOAT_EQ(chairs[0].view_points[1].z, 7.15f);
  EXPECT_EQ(chairs[1].object_id, 40);
  ASSERT_EQ(chairs[1].view_points.size(), 1u);
  EXPECT_FLOAT_EQ(chairs[1].view_points[0].z, -1.25f);
}

TEST(EpisodeDataset, ReadsGzippedHabitatLabFixture) {
  TempDir dir;
  const std::filesystem::path gz = dir.path() / "content.json.gz";
  const std::string text = readText(kFixture);
  gzFile file = gzopen(gz.c_str(), "wb");
  ASSERT_NE(file, nullptr);
  ASSERT_EQ(gzwrite(file, text.data(), static_cast<unsigned>(text.size())),
            static_cast<int>(text.size()));
  ASSERT_EQ(gzclose(file), Z_OK);
  expectEqual(readObjectNavDataset(kFixture), readObjectNavDataset(gz));
}

TEST(EpisodeDataset, ErrorsNameTheFileAndTheField) {
  const std::string good = readText(kFixture);
  ASSERT_EQ(errorOf(good), "");

  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  EXPECT_NE(errorOf("{\"episodes\": [").find("broken.json: malformed JSON"), std::string::npos);
  EXPECT_EQ(errorOf("[]"), "broken.json: field (root): expected an object, got array");
  EXPECT_EQ(errorOf("{}"), "broken.json: field episodes: missing");
  EXPECT_EQ(
      errorOf(replaced("\"start_position\": [0.5, 0.0720, 3.0]", "\"start_position\": [0.5, 3.0]")),
      "broken.json: field episodes[1].start_position: expected 3 finite numbers");
  // A start no house can hold (it would reach the renderer as an untraceable ray).
  EXPECT_EQ(errorOf(replaced("\"start_position\": [0.5, 0.0720, 3.0]",
                             "\"start_position\": [1e30, 0.0720, 3.0]")),
            "broken.json: field episodes[1].start_position: coordinates beyond 10 km");
  EXPECT_EQ(errorOf(replaced("\"episode_id\": \"1\"", "\"episode_id\": \"0\"")),
            "broken.json: field episodes[1].episode_id: '0' is also the id of episodes[0]");
  {
    // The tv monitor's only view point removed.
    const std::string view =
        good.substr(good.find("\"view_points\": [", good.find("tv_monitor_7")));
    const std::string list = view.substr(0, view.find(']', view.find("\"iou\"")) + 1);
    EXPECT_EQ(errorOf(replaced(list, "\"view_points\": []")),
              "broken.json: field goals_by_category.2azQ1b91cZZ.glb_tv_monitor[0].view_points: a "
              "goal needs at least one view point");
  }
  EXPECT_EQ(errorOf(replaced("\"scene_id\"", "\"scene\"")),
            "broken.json: field episodes[0].scene_id: missing");
  EXPECT_EQ(errorOf(replaced("\"geodesic_distance\": 3.5", "\"geodesic_distance\": \"far\"")),
            "broken.json: field episodes[1].info.geodesic_distance: expected a number");
  EXPECT_EQ(
      errorOf(
          replaced("\"start_rotation\": [0.0, 0.0, 0.0, 1.0]", "\"start_rotation\": [0, 0, 0, 0]")),
      "broken.json: field episodes[1].start_rotation: expected a unit quaternion (x, y, z, w)");
  EXPECT_EQ(errorOf(replaced("\"object_id\": 40", "\"object_id\": \"forty\"")),
            "broken.json: field goals_by_category.2azQ1b91cZZ.glb_chair[1].object_id: expected an "
            "integer");
  EXPECT_EQ(errorOf(replaced("\"position\": [3.0, 0.0720, 0.5]", "\"pos\": [3.0, 0.0720, 0.5]")),
            "broken.json: field goals_by_category.2azQ1b91cZZ.glb_tv_monitor[0].view_points[0]."
            "agent_state.position: missing");
  // An episode whose category has no goals in its scene.
  EXPECT_EQ(errorOf(replaced("\"object_category\": \"tv_monitor\"\n    }",
                             "\"object_category\": \"table\"\n    }")),
            "broken.json: field episodes[1]: no goals under "
            "goals_by_category[\"2azQ1b91cZZ.glb_table\"]");
}

TEST(EpisodeDataset, MissingFileNamesIt) {
  try {
    readObjectNavDataset("/nonexistent/episodes.json.gz");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.where(), "/nonexistent/episodes.json.gz");
  }
}

}  // namespace
}  // namespace cow
