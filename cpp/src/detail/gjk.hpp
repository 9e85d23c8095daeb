// Exact distance between two convex polytopes given by their vertices: GJK with the signed-volumes
// sub-distance algorithm (Montanari, Petrinic, Barbieri, "Improving the GJK algorithm for faster and
// more reliable distance queries between convex objects", ACM TOG 36(3), 2017), re-derived.
//
// For polytopes GJK ends after finitely many steps on the simplex of vertex pairs that carries the
// closest points, so the distance is exact up to rounding (about 1e-15 of the coordinates), not up
// to a tolerance. Stateless and thread-safe.
#pragma once

#include <Eigen/Core>

#include <limits>

namespace sqgrasp::detail {

/// A convex polytope as a vertex list in structure-of-arrays form (a view; the arrays are not owned).
struct PointSet {
  const double* x = nullptr;
  const double* y = nullptr;
  const double* z = nullptr;
  int n = 0;
  Eigen::Vector3d point(int i) const { return {x[i], y[i], z[i]}; }
  /// Index of the vertex farthest along d (the first on ties).
  int support(const Eigen::Vector3d& d) const {
    int best = 0;
    double bv = x[0] * d.x() + y[0] * d.y() + z[0] * d.z();
    for (int i = 1; i < n; ++i) {
      const double v = x[i] * d.x() + y[i] * d.y() + z[i] * d.z();
      if (v > bv) {
        bv = v;
        best = i;
      }
    }
    return best;
  }
};

struct GjkResult {
  double distance = 0.0;  ///< >= 0; 0 when the polytopes touch or overlap
  Eigen::Vector3d pa = Eigen::Vector3d::Zero(), pb = Eigen::Vector3d::Zero();  ///< closest points on A and B
  int ia = 0, ib = 0;     ///< a vertex pair of the final simplex (a warm start for the next query)
  bool overlap = false;   ///< the polytopes intersect (or touch within rounding)
  bool cut = false;       ///< stopped early: the distance is proven to be >= the cutoff given
  int iterations = 0;
};

/// Distance between conv(A) and conv(B), starting from the vertex pair (ia0, ib0). When `cutoff` is
/// finite and the search proves the distance is at least `cutoff`, it stops early with `cut` set
/// (distance then holds a lower bound >= cutoff, the points are not meaningful).
GjkResult gjk_distance(const PointSet& a, const PointSet& b, int ia0 = 0, int ib0 = 0,
                       double cutoff = std::numeric_limits<double>::infinity());

}  // namespace sqgrasp::detail
