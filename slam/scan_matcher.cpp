#include "slam/scan_matcher.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

namespace cow::slam {

void ScanMatcher::clearReference() {
  grid_stale_ = true;
  ref_x_.clear();
  ref_y_.clear();
  normal_x_.clear();
  normal_y_.clear();
}

void ScanMatcher::addReferenceRun(const float* x, const float* y, int32_t count) {
  grid_stale_ = true;
  const float reach2 = config_.neighbour_m * config_.neighbour_m;
  const auto near = [&](int32_t a, int32_t b) {
    const float dx = x[a] - x[b], dy = y[a] - y[b];
    return dx * dx + dy * dy <= reach2;
  };
  for (int32_t i = 0; i < count; ++i) {
    // The line through the nearest neighbours on either side within reach (two columns at
    // most: a dropped reading leaves a gap of one).
    int32_t lo = i, hi = i;
    for (int32_t k = i - 1; k >= std::max(0, i - 2); --k)
      if (near(i, k)) {
        lo = k;
        break;
      }
    for (int32_t k = i + 1; k <= std::min(count - 1, i + 2); ++k)
      if (near(i, k)) {
        hi = k;
        break;
      }
    if (lo == hi) continue;  // an isolated point: no line to match against
    const float dx = x[hi] - x[lo], dy = y[hi] - y[lo];
    const float length = std::sqrt(dx * dx + dy * dy);
    if (!(length > 1e-4f)) continue;
    ref_x_.push_back(x[i]);
    ref_y_.push_back(y[i]);
    normal_x_.push_back(-dy / length);
    normal_y_.push_back(dx / length);
  }
}

void ScanMatcher::buildGrid() {
  grid_stale_ = false;
  const auto n = static_cast<int32_t>(ref_x_.size());
  grid_cols_ = grid_rows_ = 0;
  grid_start_.assign(1, 0);
  if (n == 0) return;
  const auto [x_lo, x_hi] = std::minmax_element(ref_x_.begin(), ref_x_.end());
  const auto [y_lo, y_hi] = std::minmax_element(ref_y_.begin(), ref_y_.end());
  grid_x0_ = *x_lo;
  grid_y0_ = *y_lo;
  const float inv = 1.0f / config_.cell_m;
  grid_cols_ = static_cast<int32_t>((*x_hi - grid_x0_) * inv) + 1;
  grid_rows_ = static_cast<int32_t>((*y_hi - grid_y0_) * inv) + 1;
  const size_t cells = static_cast<size_t>(grid_cols_) * static_cast<size_t>(grid_rows_);
  grid_start_.assign(cells + 1, 0);
  point_cell_.resize(static_cast<size_t>(n));
  for (int32_t i = 0; i < n; ++i) {
    const auto col = static_cast<int32_t>((ref_x_[static_cast<size_t>(i)] - grid_x0_) * inv);
    const auto row = static_cast<int32_t>((ref_y_[static_cast<size_t>(i)] - grid_y0_) * inv);
    const int32_t cell = std::min(row, grid_rows_ - 1) * grid_cols_ + std::min(col, grid_cols_ - 1);
    point_cell_[static_cast<size_t>(i)] = cell;
    ++grid_start_[static_cast<size_t>(cell) + 1];
  }
  for (size_t c = 0; c < cells; ++c) grid_start_[c + 1] += grid_start_[c];
  grid_points_.resize(static_cast<size_t>(n));
  // Fill from each cell's start, in index order; grid_start_ is restored after.
  for (int32_t i = 0; i < n; ++i)
    grid_points_[static_cast<size_t>(
        grid_start_[static_cast<size_t>(point_cell_[static_cast<size_t>(i)])]++)] = i;
  for (size_t c = cells; c > 0; --c) grid_start_[c] = grid_start_[c - 1];
  grid_start_[0] = 0;
}

int32_t ScanMatcher::nearest(float px, float py, float gate) const {
  if (grid_cols_ == 0) return -1;
  const float inv = 1.0f / config_.cell_m;
  // Every point within `gate` lies in the cells `reach` around the query's.
  const auto reach = static_cast<int32_t>(std::ceil(gate * inv));
  const float fc = std::floor((px - grid_x0_) * inv), fr = std::floor((py - grid_y0_) * inv);
  if (!(fc > -1e6f && fc < 1e6f && fr > -1e6f && fr < 1e6f)) return -1;
  const auto col = static_cast<int32_t>(fc), row = static_cast<int32_t>(fr);
  float best = gate * gate;
  int32_t best_index = -1;
  for (int32_t r = std::max(0, row - reach); r <= std::min(grid_rows_ - 1, row + reach); ++r) {
    const int32_t c0 = std::max(0, col - reach), c1 = std::min(grid_cols_ - 1, col + reach);
    if (c0 > c1) continue;
    // A row of cells is one contiguous range of points.
    const int32_t first = grid_start_[static_cast<size_t>(r * grid_cols_ + c0)];
    const int32_t last = grid_start_[static_cast<size_t>(r * grid_cols_ + c1 + 1)];
    for (int32_t k = first; k < last; ++k) {
      const auto j = static_cast<size_t>(grid_points_[static_cast<size_t>(k)]);
      const float dx = ref_x_[j] - px, dy = ref_y_[j] - py;
      const float d2 = dx * dx + dy * dy;
      // Ties go to the earlier point, whatever order the cells are visited in.
      if (d2 < best || (d2 == best && best_index >= 0 && static_cast<int32_t>(j) < best_index)) {
        best = d2;
        best_index = static_cast<int32_t>(j);
      }
    }
  }
  return best_index;
}

MatchResult ScanMatcher::match(const ScanPoints& scan, const Pose2& guess, double sigma_m,
                               double sigma_rad) {
  if (grid_stale_) buildGrid();
  const double point_weight = 1.0 / (config_.point_sigma_m * config_.point_sigma_m);
  Eigen::Matrix3d prior = Eigen::Matrix3d::Zero();
  if (!(sigma_m > 0)) sigma_m = config_.prior_sigma_m;
  if (!(sigma_rad > 0)) sigma_rad = config_.prior_sigma_rad;
  prior(0, 0) = prior(1, 1) = 1.0 / (sigma_m * sigma_m);
  prior(2, 2) = 1.0 / (sigma_rad * sigma_rad);

  // Accumulates the points' normal equations at `pose` with correspondences gated at `gate`.
  struct Normal {
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    Eigen::Vector3d g = Eigen::Vector3d::Zero();
    int32_t count = 0;
    double squared = 0;
  };
  const double robust_scale2 = 1.0 / (config_.robust_m * config_.robust_m);
  const auto accumulate = [&](const Pose2& pose, float gate) {
    Normal out;
    const float c = static_cast<float>(std::cos(pose.theta));
    const float s = static_cast<float>(std::sin(pose.theta));
    const auto tx = static_cast<float>(pose.x), ty = static_cast<float>(pose.y);
    for (int32_t i = 0; i < scan.size(); ++i) {
      const float qx = scan.x[static_cast<size_t>(i)], qy = scan.y[static_cast<size_t>(i)];
      const float px = c * qx - s * qy + tx, py = s * qx + c * qy + ty;
      const int32_t m = nearest(px, py, gate);
      if (m < 0) continue;
      const auto j = static_cast<size_t>(m);
      const double nx = normal_x_[j], ny = normal_y_[j];
      const double r = nx * (px - ref_x_[j]) + ny * (py - ref_y_[j]);
      // The pose perturbed in its own frame, pose * delta: dp/dt = R, dp/dtheta = R (-qy, qx).
      const double lx = c * nx + s * ny, ly = -s * nx + c * ny;  // R^T n
      const Eigen::Vector3d jac(lx, ly, -lx * qy + ly * qx);
      // Cauchy weights (iteratively reweighted): a point past a silhouette or a corner, matched
      // to the wrong surface within the gate, pulls far less than one on its own line.
      const double w = 1.0 / (1.0 + (r * r) * robust_scale2);
      out.h += w * jac * jac.transpose();
      out.g += w * jac * r;
      out.squared += r * r;
      ++out.count;
    }
    return out;
  };

  Pose2 pose = guess;
  const int32_t coarse = std::max(1, config_.coarse_iterations);
  Normal last;
  bool converged = false;
  for (int32_t it = 0; it < config_.iterations; ++it) {
    const float t = std::min(1.0f, static_cast<float>(it) / static_cast<float>(coarse));
    const float gate = config_.first_gate_m + (config_.gate_m - config_.first_gate_m) * t;
    last = accumulate(pose, gate);
    const Pose2 offset = between(guess, pose);
    const Eigen::Vector3d e(offset.x, offset.y, offset.theta);
    const Eigen::Matrix3d h = last.h * point_weight + prior;
    const Eigen::Vector3d g = last.g * point_weight + prior * e;
    const Eigen::Vector3d step = -h.ldlt().solve(g);
    if (!step.allFinite()) break;
    pose = compose(pose, Pose2{step(0), step(1), step(2)});
    if (it >= coarse && step.cwiseAbs().maxCoeff() < config_.converged_step) {
      converged = true;  // `last`, at the final gate, holds at the pose it barely moved from
      break;
    }
  }

  MatchResult result;
  result.pose = pose;
  const Normal final_normal = converged ? last : accumulate(pose, config_.gate_m);
  result.inliers = final_normal.count;
  result.rms_m =
      final_normal.count > 0 ? std::sqrt(final_normal.squared / final_normal.count) : 0.0;
  result.information = final_normal.h * point_weight;
  result.trusted = result.inliers >= config_.min_inliers && result.rms_m <= config_.max_rms_m;
  return result;
}

}  // namespace cow::slam
