// 2-D scan matching, the front end of drift-corrected mapping: aligns a scan (points in its own
// frame) with reference points in the map's frame by point-to-line ICP (Gauss-Newton on each
// point's distance to the line through its nearest reference point and that point's
// neighbours). A prior pulls the pose toward the initial guess, so a scan that pins only some
// directions (a corridor's two walls) keeps the guess along the others instead of sliding.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "slam/pose_graph.hpp"

namespace cow::slam {

// Points as a structure of arrays (the nearest-neighbour search vectorises over them).
struct ScanPoints {
  std::vector<float> x, y;

  int32_t size() const { return static_cast<int32_t>(x.size()); }
  void clear() {
    x.clear();
    y.clear();
  }
  void push(float px, float py) {
    x.push_back(px);
    y.push_back(py);
  }
  void reserve(size_t n) {
    x.reserve(n);
    y.reserve(n);
  }
};

struct MatchConfig {
  int32_t iterations = 12;
  // Correspondences farther apart than this are outliers; the gate shrinks linearly from
  // first_gate_m to gate_m over the first coarse_iterations (a coarse guess first), after which
  // a step below converged_step (metres and radians) ends the match.
  int32_t coarse_iterations = 3;
  double converged_step = 1e-5;
  float first_gate_m = 0.4f;
  float gate_m = 0.12f;
  // A reference point's line runs through its neighbours within this distance (in the order
  // they were added: the scan's columns); a point with none has no line and is not matched.
  float neighbour_m = 0.3f;
  float cell_m = 0.2f;          // the nearest-neighbour grid's cells
  double robust_m = 0.02;       // the Cauchy kernel's scale
  double point_sigma_m = 0.03;  // a point's distance to its line, for the information
  // The guess's standard deviation when match() is given none: its prior's weight.
  double prior_sigma_m = 0.15, prior_sigma_rad = 0.1;
  int32_t min_inliers = 20;  // fewer matched points: the match is not trusted
  // The inliers' RMS distance above this: not trusted. A right match of a noiseless frame is
  // off by millimetres; wrong minima among clutter leave 3 to 5 cm.
  double max_rms_m = 0.025;
};

struct MatchResult {
  Pose2 pose;  // the scan frame's pose in the map's frame
  int32_t inliers = 0;
  double rms_m = 0;
  // (x, y, theta) in the scan's own frame, as a pose-graph edge ending at this scan wants it:
  // the points' J^T J / sigma^2 (the prior excluded).
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  bool trusted = false;
};

// Reference points with the lines through them, rebuilt per match; buffers kept.
class ScanMatcher {
 public:
  explicit ScanMatcher(MatchConfig config = {}) : config_(config) {}

  const MatchConfig& config() const { return config_; }

  // The reference: `segments` runs of points, each run in column order (a scan's points), so
  // that neighbours in a run are neighbours on the surface. Points are in the map's frame.
  void clearReference();
  void addReferenceRun(const float* x, const float* y, int32_t count);
  int32_t referenceSize() const { return static_cast<int32_t>(ref_x_.size()); }

  // Aligns `scan` (its own frame) starting from `guess` (its pose in the map's frame), whose
  // standard deviations (metres, radians; <= 0: the config's) weigh the prior.
  MatchResult match(const ScanPoints& scan, const Pose2& guess, double sigma_m = 0,
                    double sigma_rad = 0);

 private:
  // The nearest reference point to (px, py) within `gate`: its index, or -1.
  int32_t nearest(float px, float py, float gate) const;
  void buildGrid();

  MatchConfig config_;
  std::vector<float> ref_x_, ref_y_, normal_x_, normal_y_;
  // The reference binned into square cells (a counting sort, so each cell's points stay in the
  // order they were added and ties resolve alike every time): the points of cell c are
  // grid_points_[grid_start_[c] .. grid_start_[c + 1]).
  float grid_x0_ = 0, grid_y0_ = 0;
  int32_t grid_cols_ = 0, grid_rows_ = 0;
  std::vector<int32_t> grid_start_, grid_points_, point_cell_;
  bool grid_stale_ = true;
};

}  // namespace cow::slam
