#include "slam/pose_graph.hpp"

#include <cholmod.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include "engine/error.hpp"

namespace cow::slam {
namespace {

double normalizeAngle(double a) {
  a = std::remainder(a, 2.0 * M_PI);
  return a <= -M_PI ? a + 2.0 * M_PI : a;
}

Eigen::Matrix2d rotation(double theta) {
  const double c = std::cos(theta), s = std::sin(theta);
  return (Eigen::Matrix2d() << c, -s, s, c).finished();
}

// The residual of one edge and its Jacobians with respect to the two poses (Grisetti et al.,
// "A Tutorial on Graph-Based SLAM", SE(2)): e = measured^-1 * (from^-1 * to), as (x, y, theta).
struct Linearized {
  Eigen::Vector3d e;
  Eigen::Matrix3d a, b;  // de/dfrom, de/dto
};

Linearized linearize(const Pose2& from, const Pose2& to, const Pose2& measured) {
  const Eigen::Matrix2d ri = rotation(from.theta), rz = rotation(measured.theta);
  const Eigen::Vector2d ti(from.x, from.y), tj(to.x, to.y), tz(measured.x, measured.y);
  const Eigen::Matrix2d dri_t =
      (Eigen::Matrix2d() << -std::sin(from.theta), std::cos(from.theta), -std::cos(from.theta),
       -std::sin(from.theta))
          .finished();  // d(R_i^T)/dtheta_i
  Linearized l;
  l.e.head<2>() = rz.transpose() * (ri.transpose() * (tj - ti) - tz);
  l.e(2) = normalizeAngle(to.theta - from.theta - measured.theta);
  l.a.setZero();
  l.a.topLeftCorner<2, 2>() = -rz.transpose() * ri.transpose();
  l.a.block<2, 1>(0, 2) = rz.transpose() * dri_t * (tj - ti);
  l.a(2, 2) = -1;
  l.b.setZero();
  l.b.topLeftCorner<2, 2>() = rz.transpose() * ri.transpose();
  l.b(2, 2) = 1;
  return l;
}

}  // namespace

Pose2 compose(const Pose2& a, const Pose2& b) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, normalizeAngle(a.theta + b.theta)};
}

Pose2 inverse(const Pose2& a) {
  const double c = std::cos(a.theta), s = std::sin(a.theta);
  return {-c * a.x - s * a.y, s * a.x - c * a.y, normalizeAngle(-a.theta)};
}

Pose2 between(const Pose2& a, const Pose2& b) { return compose(inverse(a), b); }

// CHOLMOD's workspace and the factor whose symbolic analysis is reused while the graph's shape
// (nodes and edges) stays the same.
struct PoseGraph::Cholmod {
  cholmod_common common;
  cholmod_factor* factor = nullptr;
  size_t analysed_nodes = 0, analysed_edges = 0;
  int64_t analyses = 0;
  Cholmod() {
    cholmod_start(&common);
    common.supernodal = CHOLMOD_SUPERNODAL;
    common.print = 0;
  }
  ~Cholmod() {
    if (factor != nullptr) cholmod_free_factor(&factor, &common);
    cholmod_finish(&common);
  }
};

PoseGraph::PoseGraph(LinearSolver solver)
    : solver_(solver), cholmod_(std::make_unique<Cholmod>()) {}

PoseGraph::~PoseGraph() = default;

void PoseGraph::clear() {
  poses_.clear();
  edges_.clear();
  // The next graph may reach the same counts with other edges: its analysis is its own.
  if (cholmod_->factor != nullptr) cholmod_free_factor(&cholmod_->factor, &cholmod_->common);
  cholmod_->analysed_nodes = cholmod_->analysed_edges = 0;
}

int32_t PoseGraph::addNode(const Pose2& initial) {
  poses_.push_back({initial.x, initial.y, normalizeAngle(initial.theta)});
  return static_cast<int32_t>(poses_.size()) - 1;
}

void PoseGraph::addEdge(const PoseEdge& edge) {
  COW_ASSERT(edge.from >= 0 && edge.from < nodeCount() && edge.to >= 0 && edge.to < nodeCount() &&
             edge.from != edge.to);
  edges_.push_back(edge);
}

double PoseGraph::error() const {
  double total = 0;
  for (const PoseEdge& edge : edges_) {
    const Linearized l = linearize(poses_[static_cast<size_t>(edge.from)],
                                   poses_[static_cast<size_t>(edge.to)], edge.measured);
    total += l.e.dot(edge.information * l.e);
  }
  return total;
}

int64_t PoseGraph::analyses() const { return cholmod_->analyses; }

bool PoseGraph::solveStep(double lambda, Eigen::VectorXd& dx) {
  // Node 0 is fixed: the unknowns are nodes 1..n-1, three each.
  const int64_t free_nodes = nodeCount() - 1;
  const int64_t n = 3 * free_nodes;
  // The normal equations as 3x3 blocks: H (upper triangle of blocks) and b.
  std::vector<std::pair<std::pair<int32_t, int32_t>, Eigen::Matrix3d>> blocks;
  blocks.reserve(edges_.size() * 3 + static_cast<size_t>(free_nodes));
  std::vector<Eigen::Matrix3d> diagonal(static_cast<size_t>(free_nodes), Eigen::Matrix3d::Zero());
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  for (const PoseEdge& edge : edges_) {
    const Linearized l = linearize(poses_[static_cast<size_t>(edge.from)],
                                   poses_[static_cast<size_t>(edge.to)], edge.measured);
    const Eigen::Matrix3d& omega = edge.information;
    const int32_t i = edge.from - 1, j = edge.to - 1;  // -1: the fixed node
    if (i >= 0) {
      diagonal[static_cast<size_t>(i)] += l.a.transpose() * omega * l.a;
      b.segment<3>(3 * i) += l.a.transpose() * omega * l.e;
    }
    if (j >= 0) {
      diagonal[static_cast<size_t>(j)] += l.b.transpose() * omega * l.b;
      b.segment<3>(3 * j) += l.b.transpose() * omega * l.e;
    }
    if (i >= 0 && j >= 0) {
      const Eigen::Matrix3d off = l.a.transpose() * omega * l.b;  // rows i, columns j
      if (i < j)
        blocks.push_back({{i, j}, off});
      else
        blocks.push_back({{j, i}, off.transpose()});
    }
  }
  for (int32_t k = 0; k < free_nodes; ++k) {
    Eigen::Matrix3d& d = diagonal[static_cast<size_t>(k)];
    d.diagonal() += lambda * d.diagonal();
    blocks.push_back({{k, k}, d});
  }

  if (solver_ == LinearSolver::kDense) {
    Eigen::MatrixXd h = Eigen::MatrixXd::Zero(n, n);
    for (const auto& [at, m] : blocks) {
      h.block<3, 3>(3 * at.first, 3 * at.second) += m;
      if (at.first != at.second) h.block<3, 3>(3 * at.second, 3 * at.first) += m.transpose();
    }
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(h);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
    dx = ldlt.solve(-b);
    return dx.allFinite();
  }

  // CHOLMOD: the upper triangle as triplets (duplicates summed), stype 1 (symmetric, upper).
  cholmod_common& c = cholmod_->common;
  cholmod_triplet* t = cholmod_allocate_triplet(static_cast<size_t>(n), static_cast<size_t>(n),
                                                blocks.size() * 9, 1, CHOLMOD_REAL, &c);
  auto* rows = static_cast<int*>(t->i);
  auto* cols = static_cast<int*>(t->j);
  auto* values = static_cast<double*>(t->x);
  size_t nz = 0;
  for (const auto& [at, m] : blocks)
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) {
        const int row_index = 3 * at.first + r, col_index = 3 * at.second + col;
        if (row_index > col_index) continue;  // the lower half of a diagonal block
        rows[nz] = row_index;
        cols[nz] = col_index;
        values[nz] = m(r, col);
        ++nz;
      }
  t->nnz = nz;
  cholmod_sparse* h = cholmod_triplet_to_sparse(t, nz, &c);
  cholmod_free_triplet(&t, &c);
  if (cholmod_->factor == nullptr || cholmod_->analysed_nodes != poses_.size() ||
      cholmod_->analysed_edges != edges_.size()) {
    if (cholmod_->factor != nullptr) cholmod_free_factor(&cholmod_->factor, &c);
    cholmod_->factor = cholmod_analyze(h, &c);
    cholmod_->analysed_nodes = poses_.size();
    cholmod_->analysed_edges = edges_.size();
    ++cholmod_->analyses;
  }
  cholmod_factorize(h, cholmod_->factor, &c);
  const bool positive = c.status == CHOLMOD_OK && cholmod_->factor->minor == cholmod_->factor->n;
  if (positive) {
    cholmod_dense* rhs = cholmod_zeros(static_cast<size_t>(n), 1, CHOLMOD_REAL, &c);
    auto* r = static_cast<double*>(rhs->x);
    for (int64_t k = 0; k < n; ++k) r[k] = -b(k);
    cholmod_dense* x = cholmod_solve(CHOLMOD_A, cholmod_->factor, rhs, &c);
    dx = Eigen::Map<const Eigen::VectorXd>(static_cast<const double*>(x->x), n);
    cholmod_free_dense(&x, &c);
    cholmod_free_dense(&rhs, &c);
  }
  cholmod_free_sparse(&h, &c);
  return positive && dx.allFinite();
}

OptimizeResult PoseGraph::optimize(int32_t max_iterations, double tolerance) {
  OptimizeResult result;
  result.initial_error = result.final_error = error();
  if (nodeCount() < 2 || edges_.empty()) {
    result.converged = true;
    return result;
  }
  double lambda = 1e-6;
  Eigen::VectorXd dx;
  while (result.iterations < max_iterations) {
    ++result.iterations;
    const std::vector<Pose2> before = poses_;
    if (!solveStep(lambda, dx)) {
      lambda *= 10;  // not positive definite: damp harder
      continue;
    }
    for (int32_t k = 1; k < nodeCount(); ++k) {
      Pose2& p = poses_[static_cast<size_t>(k)];
      p.x += dx(3 * (k - 1));
      p.y += dx(3 * (k - 1) + 1);
      p.theta = normalizeAngle(p.theta + dx(3 * (k - 1) + 2));
    }
    const double now = error();
    if (now <= result.final_error) {
      result.final_error = now;
      lambda = std::max(lambda / 10, 1e-12);
      if (dx.cwiseAbs().maxCoeff() < tolerance) {
        result.converged = true;
        break;
      }
    } else {
      poses_ = before;  // worse: undo, damp harder
      lambda *= 10;
    }
  }
  return result;
}

}  // namespace cow::slam
