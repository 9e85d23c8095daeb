// Internal helpers of the quality methods (not installed): scale, numerical rank, hyperplanes through
// six points, and the input check.
#pragma once

#include "sqgrasp/quality.hpp"

#include <Eigen/Core>
#include <Eigen/QR>

#include <cmath>
#include <stdexcept>
#include <string>

namespace sqgrasp::detail {

using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Largest wrench norm: every tolerance is relative to it, so the methods do not care about units.
inline double wrench_scale(const Wrenches& w) { return w.rows() == 0 ? 0.0 : w.rowwise().norm().maxCoeff(); }

inline void require_finite(const Wrenches& w) {
  for (Eigen::Index i = 0; i < w.rows(); ++i) {
    if (!w.row(i).allFinite()) {
      throw std::invalid_argument("wrenches[" + std::to_string(i) + "] must be finite (got NaN or inf)");
    }
  }
}

/// Affine dimension of the wrench set by pivoted Gram-Schmidt: a point further than `tol` from the
/// affine hull of those picked so far adds a dimension. -1 for no wrenches. (The fast method runs the
/// same selection inside its workspace; this copy serves the hull method.)
inline int numerical_rank(const Wrenches& w, double tol) {
  if (w.rows() == 0) return -1;
  Eigen::Index i0;
  (w.rowwise() - w.colwise().mean()).rowwise().squaredNorm().maxCoeff(&i0);
  Eigen::Matrix<double, Eigen::Dynamic, 6> r = w.rowwise() - w.row(i0);
  for (int k = 0; k < 6; ++k) {
    Eigen::Index j;
    const double best = r.rowwise().squaredNorm().maxCoeff(&j);
    if (!(std::sqrt(best) > tol)) return k;
    const Eigen::Matrix<double, 1, 6> q = r.row(j) / std::sqrt(best);
    const Eigen::VectorXd along = r * q.transpose();
    r.noalias() -= along * q;
  }
  return 6;
}

/// The hyperplane n . x = d through six points, n unit (orientation arbitrary). Householder QR with
/// column pivoting of the five edges: backward stable, so the points' residuals are ~1e-16 of the
/// scale even for sliver simplices (where the normal itself is ill-determined). Returns the smallest
/// pivot relative to the largest: ~0 when the six points do not span a 5-flat.
template <class Points>
double hyperplane_through(const Points& p, Vec6& n, double& d) {
  Eigen::Matrix<double, 6, 5> e;
  for (int k = 0; k < 5; ++k) e.col(k) = p[k + 1] - p[0];
  Eigen::ColPivHouseholderQR<Eigen::Matrix<double, 6, 5>> qr(e);
  n = qr.householderQ() * Vec6::Unit(5);
  n.normalize();
  d = 0.0;
  for (int k = 0; k < 6; ++k) d += n.dot(p[k]);
  d /= 6.0;
  const auto& r = qr.matrixQR();
  const double big = std::abs(r(0, 0));
  return big > 0.0 ? std::abs(r(4, 4)) / big : 0.0;
}

/// fast_quality (on the calling thread's workspace) with grasp_quality's volume fallback: when the
/// double hull fails on more than `exact_fallback_wrenches` wrenches (< 0: never), the volume is taken
/// from the wrenches joggled by 1e-7, then 1e-6, of their scale before CGAL's exact hull is tried.
QualityResult fast_quality_bounded(const Wrenches& wrenches, bool compute_volume, int exact_fallback_wrenches);

}  // namespace sqgrasp::detail
