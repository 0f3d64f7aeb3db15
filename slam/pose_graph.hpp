// An SE(2) pose graph, the back end of drift-corrected mapping: nodes are poses in the map's
// plane, edges are measured relative poses (odometry, scan matches, loop closures) with their
// information matrices, and optimize() finds the poses that fit the edges best (least squares,
// Levenberg-Marquardt). The sparse normal equations are factored by SuiteSparse CHOLMOD
// (supernodal), whose symbolic analysis is kept while the graph's shape does not change.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

namespace cow::slam {

// A pose in the plane: position (metres) and heading theta (radians, counter-clockwise from +x
// toward +y), always in (-pi, pi].
struct Pose2 {
  double x = 0, y = 0, theta = 0;
};

// `a` then `b` (b expressed in a's frame), and the inverse.
Pose2 compose(const Pose2& a, const Pose2& b);
Pose2 inverse(const Pose2& a);
// `b` in `a`'s frame: compose(a, between(a, b)) == b.
Pose2 between(const Pose2& a, const Pose2& b);

// A measurement of node `to`'s pose in node `from`'s frame.
struct PoseEdge {
  int32_t from = 0, to = 0;
  Pose2 measured;
  Eigen::Matrix3d information = Eigen::Matrix3d::Identity();  // (x, y, theta), symmetric
};

enum class LinearSolver {
  kCholmod,  // sparse supernodal Cholesky: what runs
  kDense,    // Eigen's dense LDLT of the same system: the reference the tests compare against
};

struct OptimizeResult {
  int32_t iterations = 0;
  double initial_error = 0, final_error = 0;  // sum of e^T Omega e over the edges
  bool converged = false;                     // the step fell below the tolerance
};

class PoseGraph {
 public:
  explicit PoseGraph(LinearSolver solver = LinearSolver::kCholmod);
  ~PoseGraph();
  PoseGraph(const PoseGraph&) = delete;
  PoseGraph& operator=(const PoseGraph&) = delete;

  // Forgets every node and edge (a new episode); buffers and CHOLMOD's workspace are kept.
  void clear();
  // Adds a node at its initial estimate; returns its index. Node 0 is held fixed (the gauge).
  int32_t addNode(const Pose2& initial);
  void addEdge(const PoseEdge& edge);

  // Levenberg-Marquardt from the current estimates until the largest step is below
  // `tolerance` (metres and radians) or `max_iterations`.
  OptimizeResult optimize(int32_t max_iterations = 30, double tolerance = 1e-9);

  int32_t nodeCount() const { return static_cast<int32_t>(poses_.size()); }
  const Pose2& pose(int32_t node) const { return poses_[static_cast<size_t>(node)]; }
  double error() const;
  // Symbolic analyses CHOLMOD ran so far: one per change of the graph's shape, not per solve.
  int64_t analyses() const;

 private:
  struct Cholmod;
  // Solves (H + lambda diag(H)) dx = -b over the free nodes; false if not positive definite.
  bool solveStep(double lambda, Eigen::VectorXd& dx);

  LinearSolver solver_;
  std::vector<Pose2> poses_;
  std::vector<PoseEdge> edges_;
  std::unique_ptr<Cholmod> cholmod_;
};

}  // namespace cow::slam
