// The SE(2) pose graph: a loop with exact measurements and 0.2 m of drift in its start is brought
// back to the true poses; CHOLMOD's answer equals a dense solve of the same system on random
// graphs; the symbolic analysis is reused while the graph's shape stays the same.
#include "slam/pose_graph.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace cow::slam {
namespace {

double angleDifference(double a, double b) { return std::abs(std::remainder(a - b, 2 * M_PI)); }

TEST(Pose2, ComposeBetweenAndInverseAgree) {
  const Pose2 a{1.0, -2.0, 0.7}, b{0.3, 0.4, -2.9};
  const Pose2 ab = compose(a, b);
  const Pose2 back = compose(a, between(a, ab));
  EXPECT_NEAR(back.x, ab.x, 1e-12);
  EXPECT_NEAR(back.y, ab.y, 1e-12);
  EXPECT_NEAR(angleDifference(back.theta, ab.theta), 0, 1e-12);
  const Pose2 identity = compose(a, inverse(a));
  EXPECT_NEAR(identity.x, 0, 1e-12);
  EXPECT_NEAR(identity.y, 0, 1e-12);
  EXPECT_NEAR(identity.theta, 0, 1e-12);
  // A quarter turn then a step along the new x goes along the old y.
  const Pose2 turned = compose({0, 0, M_PI / 2}, {1, 0, 0});
  EXPECT_NEAR(turned.x, 0, 1e-12);
  EXPECT_NEAR(turned.y, 1, 1e-12);
  EXPECT_GT(compose({0, 0, 3.0}, {0, 0, 0.5}).theta, -M_PI) << "wrapped into (-pi, pi]";
}

// 48 poses around a 3 m circle, facing along it.
std::vector<Pose2> circle(int n) {
  std::vector<Pose2> poses;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * M_PI * k / n;
    poses.push_back({3 * std::cos(a), 3 * std::sin(a), a + M_PI / 2});
  }
  return poses;
}

TEST(PoseGraph, ALoopClosureRemovesTheDrift) {
  const std::vector<Pose2> truth = circle(48);
  const int n = static_cast<int>(truth.size());
  PoseGraph graph;
  // The initial estimates drift away along the loop: 0.2 m (and 0.05 rad) by its end.
  double start_error = 0;
  for (int k = 0; k < n; ++k) {
    const double f = static_cast<double>(k) / (n - 1);
    const Pose2 drift{0.16 * f, 0.12 * f, 0.05 * f};
    const Pose2 initial = k == 0 ? truth[0] : compose(truth[k], drift);
    graph.addNode(initial);
    start_error = std::max(start_error, std::hypot(initial.x - truth[k].x, initial.y - truth[k].y));
  }
  EXPECT_NEAR(start_error, 0.2, 1e-9);
  // Odometry between neighbours and the loop closure back to the start, all exact.
  for (int k = 0; k < n; ++k) {
    const int next = (k + 1) % n;
    PoseEdge edge{k, next, between(truth[k], truth[next])};
    edge.information.diagonal() << 100, 100, 400;
    graph.addEdge(edge);
  }
  const OptimizeResult result = graph.optimize();
  EXPECT_TRUE(result.converged);
  EXPECT_GT(result.initial_error, 1.0);
  EXPECT_LT(result.final_error, 1e-12);
  for (int k = 0; k < n; ++k) {
    EXPECT_LT(std::hypot(graph.pose(k).x - truth[k].x, graph.pose(k).y - truth[k].y), 1e-3) << k;
    EXPECT_LT(angleDifference(graph.pose(k).theta, truth[k].theta), 1e-3) << k;
  }
}

// A random walk with noisy odometry and loop closures between nearby poses.
void randomGraph(PoseGraph& graph, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<Pose2> truth{{0, 0, 0}};
  for (int k = 1; k < 30; ++k)
    truth.push_back(compose(truth.back(), {0.25 + 0.1 * uniform(rng), 0.0, noise(rng) * 10}));
  Pose2 estimate = truth[0];
  graph.addNode(estimate);
  for (int k = 1; k < 30; ++k) {
    Pose2 measured = between(truth[k - 1], truth[k]);
    measured.x += noise(rng), measured.y += noise(rng), measured.theta += noise(rng);
    estimate = compose(estimate, measured);
    graph.addNode(estimate);
    PoseEdge odometry{k - 1, k, measured};
    odometry.information.diagonal() << 50 + 50 * uniform(rng), 50, 200;
    odometry.information(0, 1) = odometry.information(1, 0) = 5;
    graph.addEdge(odometry);
  }
  for (int k = 5; k < 30; k += 4) {
    const int earlier = static_cast<int>(uniform(rng) * (k - 2));
    Pose2 measured = between(truth[earlier], truth[k]);
    measured.x += noise(rng) * 0.2, measured.y += noise(rng) * 0.2;
    graph.addEdge({earlier, k, measured, Eigen::Matrix3d::Identity() * 30});
  }
}

TEST(PoseGraph, CholmodGivesTheDenseSolvesAnswer) {
  for (const uint32_t seed : {1u, 2u, 3u}) {
    PoseGraph sparse(LinearSolver::kCholmod), dense(LinearSolver::kDense);
    randomGraph(sparse, seed);
    randomGraph(dense, seed);
    // The same optimum; not the same iteration count: near it the steps are rounding noise of
    // the BLAS underneath, which the stopping rule sees differently (7 against 15 seen).
    const OptimizeResult a = sparse.optimize(), b = dense.optimize();
    EXPECT_TRUE(a.converged) << seed;
    EXPECT_LT(a.final_error, a.initial_error * 0.5) << seed;
    EXPECT_NEAR(a.final_error, b.final_error, 1e-9 * b.final_error) << seed;
    for (int k = 0; k < sparse.nodeCount(); ++k) {
      EXPECT_NEAR(sparse.pose(k).x, dense.pose(k).x, 1e-9) << seed << " node " << k;
      EXPECT_NEAR(sparse.pose(k).y, dense.pose(k).y, 1e-9) << seed << " node " << k;
      EXPECT_NEAR(angleDifference(sparse.pose(k).theta, dense.pose(k).theta), 0, 1e-9);
    }
  }
}

TEST(PoseGraph, TheSymbolicAnalysisIsReusedUntilTheGraphChanges) {
  PoseGraph graph;
  randomGraph(graph, 7);
  const OptimizeResult first = graph.optimize();
  ASSERT_GT(first.iterations, 1);
  EXPECT_EQ(graph.analyses(), 1) << "one analysis for every iteration's factorization";
  graph.optimize();
  EXPECT_EQ(graph.analyses(), 1);
  const int32_t node = graph.addNode(compose(graph.pose(graph.nodeCount() - 1), {0.3, 0, 0}));
  graph.addEdge({node - 1, node, {0.3, 0, 0}});
  graph.optimize();
  EXPECT_EQ(graph.analyses(), 2) << "a new node and edge: analysed again";
}

// A new episode reuses the graph: cleared, it solves a new graph exactly as a fresh one does.
TEST(PoseGraph, AClearedGraphSolvesLikeANewOne) {
  PoseGraph reused, fresh;
  randomGraph(reused, 4);
  reused.optimize();
  reused.clear();
  EXPECT_EQ(reused.nodeCount(), 0);
  EXPECT_EQ(reused.error(), 0.0);
  randomGraph(reused, 5);
  randomGraph(fresh, 5);
  const OptimizeResult a = reused.optimize(), b = fresh.optimize();
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.final_error, b.final_error);
  for (int k = 0; k < fresh.nodeCount(); ++k) {
    EXPECT_EQ(reused.pose(k).x, fresh.pose(k).x) << k;
    EXPECT_EQ(reused.pose(k).theta, fresh.pose(k).theta) << k;
  }
}

}  // namespace
}  // namespace cow::slam
