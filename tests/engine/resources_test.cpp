#include "engine/resources.hpp"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace cow {
namespace {

struct Navmesh {
  std::string name;
  int32_t polygons = 0;
};
struct TextCache {
  std::vector<float> features;
};

// Records destruction order through a shared log.
struct Tracker {
  std::vector<std::string>* log;
  std::string name;
  ~Tracker() { log->push_back(name); }
};
struct Older : Tracker {};
struct Newer : Tracker {};

TEST(Resources, EmplaceGetFindByType) {
  Resources r;
  EXPECT_EQ(r.find<Navmesh>(), nullptr);
  EXPECT_FALSE(r.has<Navmesh>());
  Navmesh& n = r.emplace<Navmesh>(Navmesh{"house_3", 412});
  r.emplace<TextCache>(TextCache{{1.0f, 2.0f}});
  EXPECT_EQ(&r.get<Navmesh>(), &n);
  EXPECT_EQ(r.get<Navmesh>().polygons, 412);
  EXPECT_EQ(r.find<TextCache>()->features.size(), 2u);
  EXPECT_TRUE(r.has<TextCache>());
  EXPECT_EQ(r.size(), 2u);

  const Resources& cr = r;
  EXPECT_EQ(cr.get<Navmesh>().name, "house_3");
  EXPECT_EQ(cr.find<TextCache>(), r.find<TextCache>());
}

TEST(Resources, ReferencesStayValidAsOthersAreAdded) {
  Resources r;
  Navmesh& n = r.emplace<Navmesh>();
  n.polygons = 9;
  r.emplace<TextCache>();
  r.emplace<int>(3);
  r.emplace<double>(2.5);
  EXPECT_EQ(&r.get<Navmesh>(), &n);
  EXPECT_EQ(n.polygons, 9);
  EXPECT_EQ(r.get<double>(), 2.5);
}

TEST(Resources, EraseDestroysAndAllowsReplacing) {
  Resources r;
  r.emplace<Navmesh>(Navmesh{"a", 1});
  EXPECT_TRUE(r.erase<Navmesh>());
  EXPECT_FALSE(r.erase<Navmesh>());
  EXPECT_EQ(r.find<Navmesh>(), nullptr);
  r.emplace<Navmesh>(Navmesh{"b", 2});
  EXPECT_EQ(r.get<Navmesh>().name, "b");
}

TEST(Resources, DestroysNewestFirst) {
  std::vector<std::string> log;
  {
    Resources r;
    r.emplace<Older>(Older{{&log, "older"}});
    log.clear();  // the temporary moved from
    r.emplace<Newer>(Newer{{&log, "newer"}});
    log.clear();
  }
  EXPECT_EQ(log, (std::vector<std::string>{"newer", "older"}));
}

using ResourcesDeathTest = ::testing::Test;

TEST_F(ResourcesDeathTest, MissingOrDuplicateIsAProgrammerError) {
  Resources r;
  EXPECT_DEATH(r.get<Navmesh>(), "never emplaced");
  r.emplace<Navmesh>();
  EXPECT_DEATH(r.emplace<Navmesh>(), "internal error");
}

}  // namespace
}  // namespace cow
