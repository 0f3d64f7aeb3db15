#include "slam/scan_matcher.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace cow::slam {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Segment {
  double x0, y0, x1, y1;
};

// A 4 m x 6 m room with a 0.6 m box and a wall stub, as segments: enough structure to pin every
// direction.
std::vector<Segment> room() {
  return {{-2, -3, 2, -3},      {2, -3, 2, 3},        {2, 3, -2, 3},
          {-2, 3, -2, -3},      {0.5, 0.5, 1.1, 0.5}, {1.1, 0.5, 1.1, 1.1},
          {1.1, 1.1, 0.5, 1.1}, {0.5, 1.1, 0.5, 0.5}, {-2, -1, -1.2, -1}};
}

// Two parallel walls along x: a corridor that pins y and theta but not x.
std::vector<Segment> corridor() { return {{-20, -1, 20, -1}, {-20, 1, 20, 1}}; }

// The nearest hit of the ray from (ox, oy) along (dx, dy); +inf for none.
double castRay(const std::vector<Segment>& walls, double ox, double oy, double dx, double dy) {
  double best = std::numeric_limits<double>::infinity();
  for (const Segment& w : walls) {
    const double ex = w.x1 - w.x0, ey = w.y1 - w.y0;
    const double denom = dx * ey - dy * ex;
    if (std::abs(denom) < 1e-12) continue;
    const double t = ((w.x0 - ox) * ey - (w.y0 - oy) * ex) / denom;
    const double u = ((w.x0 - ox) * dy - (w.y0 - oy) * dx) / denom;
    if (t > 1e-9 && u >= 0 && u <= 1) best = std::min(best, t);
  }
  return best;
}

// A scan from `pose` as a depth camera's columns give it: `columns` rays spread over a 90 degree
// field of view, points in the scan's own frame (x forward, y to the side), in column order.
ScanPoints scanFrom(const std::vector<Segment>& walls, const Pose2& pose, int32_t columns = 112) {
  ScanPoints scan;
  for (int32_t k = 0; k < columns; ++k) {
    const double slope = (k + 0.5) / columns * 2.0 - 1.0;  // tan of the ray's angle, -1..1
    const double lx = 1.0 / std::hypot(1.0, slope), ly = slope / std::hypot(1.0, slope);
    const Pose2 dir = compose(Pose2{0, 0, pose.theta}, Pose2{lx, ly, 0});
    const double range = castRay(walls, pose.x, pose.y, dir.x, dir.y);
    if (!(range < 10.0)) continue;
    scan.push(static_cast<float>(lx * range), static_cast<float>(ly * range));
  }
  return scan;
}

// The scan's points placed at `pose`, as one reference run.
void addAsReference(ScanMatcher& matcher, const ScanPoints& scan, const Pose2& pose) {
  std::vector<float> x, y;
  for (int32_t i = 0; i < scan.size(); ++i) {
    const Pose2 p =
        compose(pose, Pose2{scan.x[static_cast<size_t>(i)], scan.y[static_cast<size_t>(i)], 0});
    x.push_back(static_cast<float>(p.x));
    y.push_back(static_cast<float>(p.y));
  }
  matcher.addReferenceRun(x.data(), y.data(), static_cast<int32_t>(x.size()));
}

TEST(ScanMatcherTest, RecoversAKnownOffsetBetweenTwoViews) {
  const std::vector<Segment> walls = room();
  ScanMatcher matcher;
  // The reference: two views from the keyframes before (a local map), where they truly were.
  const Pose2 a{0.2, -1.5, kPi / 2}, b{-0.3, -1.2, kPi / 2 + 0.4};
  addAsReference(matcher, scanFrom(walls, a), a);
  addAsReference(matcher, scanFrom(walls, b), b);
  const Pose2 truth{0.05, -0.9, kPi / 2 + 0.2};
  const ScanPoints scan = scanFrom(walls, truth);
  for (const Pose2 error : {Pose2{0.15, -0.1, 0.08}, Pose2{-0.12, 0.1, -0.06}, Pose2{0, 0.2, 0}}) {
    const Pose2 guess{truth.x + error.x, truth.y + error.y, truth.theta + error.theta};
    const MatchResult r = matcher.match(scan, guess);
    EXPECT_TRUE(r.trusted) << r.inliers << " inliers, rms " << r.rms_m;
    EXPECT_NEAR(r.pose.x, truth.x, 0.01);
    EXPECT_NEAR(r.pose.y, truth.y, 0.01);
    EXPECT_NEAR(std::remainder(r.pose.theta - truth.theta, 2 * kPi), 0.0, 0.005);
    EXPECT_LT(r.rms_m, 0.01);  // the same walls, so the lines fit to sampling precision
    EXPECT_GT(r.inliers, scan.size() * 8 / 10);
  }
}

TEST(ScanMatcherTest, ACorridorKeepsTheGuessAlongItAndCorrectsAcrossIt) {
  const std::vector<Segment> walls = corridor();
  ScanMatcher matcher;
  const Pose2 a{0, 0, 0.3};
  addAsReference(matcher, scanFrom(walls, a), a);
  const Pose2 truth{0.3, 0.1, 0.25};
  const Pose2 guess{0.45, 0.25, 0.2};  // 0.15 m ahead along it, 0.15 m across, 0.05 rad
  const MatchResult r = matcher.match(scanFrom(walls, truth), guess);
  EXPECT_TRUE(r.trusted);
  EXPECT_NEAR(r.pose.y, truth.y, 0.01);  // across: pinned by the walls
  EXPECT_NEAR(r.pose.theta, truth.theta, 0.005);
  EXPECT_NEAR(r.pose.x, guess.x, 0.03);  // along: nothing says otherwise, the prior holds
  // The information says so: in the map's frame (it is given in the scan's), along the corridor
  // it is tiny next to across.
  const double c = std::cos(r.pose.theta), s = std::sin(r.pose.theta);
  Eigen::Matrix2d rotation;
  rotation << c, -s, s, c;
  const Eigen::Matrix2d in_map =
      rotation * r.information.topLeftCorner<2, 2>() * rotation.transpose();
  EXPECT_LT(in_map(0, 0), 1e-3 * in_map(1, 1));
  EXPECT_GT(in_map(1, 1), 1e4);  // a hundred points a few centimetres off their line
}

TEST(ScanMatcherTest, AScanOfSomewhereElseIsNotTrusted) {
  ScanMatcher matcher;
  const Pose2 a{0, 0, 0};
  addAsReference(matcher, scanFrom(corridor(), a), a);
  const MatchResult far = matcher.match(scanFrom(room(), Pose2{0, 0, 0}), a);
  EXPECT_FALSE(far.trusted) << far.inliers << " inliers, rms " << far.rms_m;
  matcher.clearReference();
  EXPECT_EQ(matcher.referenceSize(), 0);
  const MatchResult none = matcher.match(scanFrom(room(), a), a);
  EXPECT_FALSE(none.trusted);
  EXPECT_EQ(none.inliers, 0);
  EXPECT_DOUBLE_EQ(none.pose.x, a.x);  // only the prior: the guess stands
}

TEST(ScanMatcherTest, IsolatedPointsGetNoLine) {
  ScanMatcher matcher;
  const float x[] = {0, 1, 1.05f, 1.1f, 3};
  const float y[] = {0, 1, 1, 1, 3};
  matcher.addReferenceRun(x, y, 5);
  EXPECT_EQ(matcher.referenceSize(), 3);  // the two lone points are dropped
}

}  // namespace
}  // namespace cow::slam
