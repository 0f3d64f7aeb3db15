// Tests of floor-plan polygons (scenes/polygon.hpp): areas, containment, and triangulations
// checked by the area they cover and the points they hold.
#include "scenes/polygon.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace cow {
namespace {

float coveredArea(std::span<const Vec2f> polygon) {
  float area = 0;
  for (const auto& t : triangulatePolygon(polygon))
    area += std::abs(signedArea2(std::array{polygon[t[0]], polygon[t[1]], polygon[t[2]]})) / 2;
  return area;
}

bool inTriangles(std::span<const Vec2f> polygon, Vec2f p) {
  for (const auto& t : triangulatePolygon(polygon))
    if (pointInPolygon(std::array{polygon[t[0]], polygon[t[1]], polygon[t[2]]}, p)) return true;
  return false;
}

TEST(Polygon, AreaSignSaysWhichWayRound) {
  const std::vector<Vec2f> square = {{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  EXPECT_FLOAT_EQ(signedArea2(square), 8);
  const std::vector<Vec2f> reversed(square.rbegin(), square.rend());
  EXPECT_FLOAT_EQ(signedArea2(reversed), -8);
  EXPECT_TRUE(pointInPolygon(square, {1, 1}));
  EXPECT_FALSE(pointInPolygon(square, {3, 1}));
  EXPECT_TRUE(isConvex(square));
}

TEST(Polygon, ConvexOutlinesAreFans) {
  const std::vector<Vec2f> hexagon = {{0, 0}, {2, 0}, {3, 1}, {2, 2}, {0, 2}, {-1, 1}};
  const auto triangles = triangulatePolygon(hexagon);
  ASSERT_EQ(triangles.size(), 4u);
  for (uint32_t i = 0; i < 4; ++i)
    EXPECT_EQ(triangles[i], (std::array<uint32_t, 3>{0, i + 1, i + 2}));
}

// Both ways round, concave outlines are covered exactly, notches left out, and every triangle
// turns the way its polygon does.
TEST(Polygon, ConcaveOutlinesAreCutIntoEars) {
  const std::vector<Vec2f> l_shape = {{0, 0}, {0, 3}, {4, 3}, {4, 2}, {1, 2}, {1, 0}};
  const std::vector<Vec2f> u_shape = {{0, 0}, {3, 0}, {3, 3}, {2, 3},
                                      {2, 1}, {1, 1}, {1, 3}, {0, 3}};
  // A star: five spikes round the origin.
  std::vector<Vec2f> star_points;
  for (int k = 0; k < 10; ++k) {
    const float a = static_cast<float>(k) * std::numbers::pi_v<float> / 5;
    const float r = k % 2 == 0 ? 2.0f : 0.8f;
    star_points.push_back({r * std::cos(a), r * std::sin(a)});
  }
  const std::vector<Vec2f> star = star_points;
  for (const auto* outline : {&l_shape, &u_shape, &star}) {
    for (bool reverse : {false, true}) {
      std::vector<Vec2f> p = *outline;
      if (reverse) std::reverse(p.begin(), p.end());
      EXPECT_FALSE(isConvex(p));
      const auto triangles = triangulatePolygon(p);
      EXPECT_EQ(triangles.size(), p.size() - 2);
      EXPECT_NEAR(coveredArea(p), std::abs(signedArea2(p)) / 2, 1e-4f);
      for (const auto& t : triangles)
        EXPECT_GT(signedArea2(std::array{p[t[0]], p[t[1]], p[t[2]]}) * signedArea2(p), 0);
    }
  }
  EXPECT_TRUE(inTriangles(l_shape, {0.5f, 0.5f}));
  EXPECT_TRUE(inTriangles(l_shape, {3.5f, 2.5f}));
  EXPECT_FALSE(inTriangles(l_shape, {3, 1}));
  EXPECT_FALSE(inTriangles(u_shape, {1.5f, 2}));  // between the U's arms
  EXPECT_TRUE(inTriangles(u_shape, {1.5f, 0.5f}));
  EXPECT_FALSE(inTriangles(star, {1.2f, 0.2f * 1.2f + 0.6f}));
  EXPECT_TRUE(inTriangles(star, {0.1f, 0.1f}));
}

// Collinear corners (a wall's joint on a room's side) neither break nor add area.
TEST(Polygon, CollinearCornersAreHarmless) {
  const std::vector<Vec2f> p = {{0, 0}, {1, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  EXPECT_NEAR(coveredArea(p), 3, 1e-5f);
}

}  // namespace
}  // namespace cow
