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

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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
    int best = 0, i = 1;
    double bv = x[0] * d.x() + y[0] * d.y() + z[0] * d.z();
#if defined(__SSE2__)
    if (n >= 8) i = support_lanes(d, best, bv);
#endif
    for (; i < n; ++i) {
      const double v = x[i] * d.x() + y[i] * d.y() + z[i] * d.z();
      if (v > bv) {
        bv = v;
        best = i;
      }
    }
    return best;
  }
  /// The smallest d . p over the points (not bit-tied to support(): only used for bounds with slack).
  double min_along(const Eigen::Vector3d& d) const {
    int i = 0;
    double m = std::numeric_limits<double>::infinity();
#if defined(__SSE2__)
    if (n >= 4) {
      const __m128d dx = _mm_set1_pd(d.x()), dy = _mm_set1_pd(d.y()), dz = _mm_set1_pd(d.z());
      __m128d m0 = _mm_set1_pd(m), m1 = m0;
      for (; i + 4 <= n; i += 4) {
        m0 = _mm_min_pd(m0,
                        _mm_add_pd(_mm_add_pd(_mm_mul_pd(_mm_loadu_pd(x + i), dx), _mm_mul_pd(_mm_loadu_pd(y + i), dy)),
                                   _mm_mul_pd(_mm_loadu_pd(z + i), dz)));
        m1 = _mm_min_pd(
            m1, _mm_add_pd(_mm_add_pd(_mm_mul_pd(_mm_loadu_pd(x + i + 2), dx), _mm_mul_pd(_mm_loadu_pd(y + i + 2), dy)),
                           _mm_mul_pd(_mm_loadu_pd(z + i + 2), dz)));
      }
      double l[2];
      _mm_storeu_pd(l, _mm_min_pd(m0, m1));
      m = std::min(l[0], l[1]);
    }
#endif
    for (; i < n; ++i) m = std::min(m, x[i] * d.x() + y[i] * d.y() + z[i] * d.z());
    return m;
  }

 private:
#if defined(__SSE2__)
  // The scalar loop is one long chain of compares; four independent lanes (two SSE2 pairs) cut it
  // to a quarter. Each product is the scalar one's (x dx + y dy) + z dz, so the values are bit for
  // bit the same, and a lane keeps its first maximum, then the lanes' smallest index among equal
  // maxima wins: the same vertex as the scalar loop. Covers the first multiple of 4 vertices; returns
  // where the scalar loop goes on.
  int support_lanes(const Eigen::Vector3d& d, int& best, double& bv) const {
    const __m128d dx = _mm_set1_pd(d.x()), dy = _mm_set1_pd(d.y()), dz = _mm_set1_pd(d.z());
    auto dot = [&](int i) {
      return _mm_add_pd(_mm_add_pd(_mm_mul_pd(_mm_loadu_pd(x + i), dx), _mm_mul_pd(_mm_loadu_pd(y + i), dy)),
                        _mm_mul_pd(_mm_loadu_pd(z + i), dz));
    };
    auto pick = [](__m128d take, __m128d a, __m128d b) {
      return _mm_or_pd(_mm_and_pd(take, a), _mm_andnot_pd(take, b));
    };
    __m128d b0 = dot(0), b1 = dot(2);
    __m128d i0 = _mm_set_pd(1.0, 0.0), i1 = _mm_set_pd(3.0, 2.0);  // indices, exact as doubles
    __m128d c0 = i0, c1 = i1;
    const __m128d four = _mm_set1_pd(4.0);
    const int end = n & ~3;
    for (int i = 4; i < end; i += 4) {
      c0 = _mm_add_pd(c0, four);
      c1 = _mm_add_pd(c1, four);
      const __m128d v0 = dot(i), v1 = dot(i + 2);
      const __m128d g0 = _mm_cmpgt_pd(v0, b0), g1 = _mm_cmpgt_pd(v1, b1);
      b0 = pick(g0, v0, b0);
      b1 = pick(g1, v1, b1);
      i0 = pick(g0, c0, i0);
      i1 = pick(g1, c1, i1);
    }
    double lv[4], li[4];
    _mm_storeu_pd(lv, b0);
    _mm_storeu_pd(lv + 2, b1);
    _mm_storeu_pd(li, i0);
    _mm_storeu_pd(li + 2, i1);
    bv = lv[0];
    double bi = li[0];
    for (int k = 1; k < 4; ++k)
      if (lv[k] > bv || (lv[k] == bv && li[k] < bi)) {
        bv = lv[k];
        bi = li[k];
      }
    best = static_cast<int>(bi);
    return end;
  }
#endif
};

/// Vertex pairs (index in A, index in B) of a GJK simplex: where the last run ended, to start the next
/// one between the same two sets there (at new poses). n == 0: no simplex (start from a vertex pair).
struct GjkSimplex {
  int n = 0;
  int a[3] = {0, 0, 0}, b[3] = {0, 0, 0};
};

struct GjkResult {
  double distance = 0.0;  ///< >= 0; 0 when the polytopes touch or overlap
  Eigen::Vector3d pa = Eigen::Vector3d::Zero(), pb = Eigen::Vector3d::Zero();  ///< closest points on A and B
  int ia = 0, ib = 0;    ///< a vertex pair of the final simplex (a warm start for the next query)
  bool overlap = false;  ///< the polytopes intersect (or touch within rounding)
  bool cut = false;      ///< stopped early: the distance is proven to be >= the cutoff given
  int iterations = 0;
  /// The last search direction (from B toward A; on a cut the separating one), zero when none.
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  /// The simplex the run ended on (the closest features, or where a cut stopped); empty after an overlap.
  GjkSimplex simplex;
};

/// Distance between conv(A) and conv(B), starting from the vertex pair (ia0, ib0). When `cutoff` is
/// finite and the search proves the distance is at least `cutoff`, it stops early with `cut` set
/// (distance then holds a lower bound >= cutoff, the points are not meaningful).
GjkResult gjk_distance(const PointSet& a, const PointSet& b, int ia0 = 0, int ib0 = 0,
                       double cutoff = std::numeric_limits<double>::infinity());

/// The same search started from a simplex of an earlier run (`start`, indices valid for a and b): when
/// the sets moved a little, that run's closest features usually still are, and the search ends in
/// one or two iterations instead of four to six. Falls back to the pair (ia0, ib0) when `start` is empty.
GjkResult gjk_distance(const PointSet& a, const PointSet& b, const GjkSimplex& start, int ia0, int ib0,
                       double cutoff = std::numeric_limits<double>::infinity());

}  // namespace sqgrasp::detail
