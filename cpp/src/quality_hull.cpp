// The exact reference: CGAL's 6-D triangulation. This is the only translation unit that includes CGAL's
// dD triangulation (it takes ~10 s and ~1 GB to compile), so keep it that way.
#include "quality_detail.hpp"

#include <CGAL/Epick_d.h>
#include <CGAL/Triangulation.h>

#include <algorithm>
#include <array>
#include <limits>
#include <vector>

namespace sqgrasp {

namespace {
using Kernel = CGAL::Epick_d<CGAL::Dimension_tag<6>>;
using Triangulation = CGAL::Triangulation<Kernel>;
using Point = Kernel::Point_d;
using detail::Vec6;

Vec6 to_vec(const Point& p) {
  Vec6 v;
  for (int k = 0; k < 6; ++k) v[k] = p[k];
  return v;
}
}  // namespace

QualityResult hull_quality(const Wrenches& w) {
  detail::require_finite(w);
  QualityResult out;
  out.method = QualityMethod::Hull;
  const Eigen::Index n = w.rows();
  if (n == 0) return out;  // rank -1: no wrenches, no hull

  std::vector<Point> points;
  points.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) points.emplace_back(w.row(i).data(), w.row(i).data() + 6);
  const double scale = detail::wrench_scale(w);
  // The rank users see is numerical, as the fast method's: rounding makes a single contact's eight
  // coplanar wrenches span 6-D exactly, which says nothing about the grasp.
  out.rank = detail::numerical_rank(w, 1e-10 * scale);
  Triangulation t(6);
  t.insert(points.begin(), points.end());     // spatially sorted insertion; exact predicates (Epick_d)
  if (t.current_dimension() < 6) return out;  // exactly lower-dimensional: no interior, epsilon and volume 0

  // A facet plane computed in double from a sliver simplex can be far off (condition ~1e16; a naive
  // epsilon was off by up to 0.34 on grasp sets). Keep a plane only when every wrench lies on its
  // inner side within this: then it really supports the set, whatever simplex it came from.
  const double support_tol = 1e-9 * scale;

  // Inside/outside exactly: a walk with exact orientation predicates. The plane distances below are
  // then only needed for the size of epsilon, never for its sign.
  Triangulation::Locate_type where;
  Triangulation::Face face(6);
  Triangulation::Facet facet;
  const double zero[6] = {0, 0, 0, 0, 0, 0};
  t.locate(Point(zero, zero + 6), where, face, facet);
  const bool inside = where != Triangulation::OUTSIDE_CONVEX_HULL && where != Triangulation::OUTSIDE_AFFINE_HULL;

  double nearest = std::numeric_limits<double>::infinity();
  Vec6 nearest_normal = Vec6::Zero();
  double volume = 0.0;
  int kept = 0;
  std::array<Vec6, 7> p;
  Eigen::VectorXd heights(n);
  for (auto c = t.full_cells_begin(); c != t.full_cells_end(); ++c) {
    if (!t.is_infinite(c)) {
      // A finite cell is a simplex of the hull's triangulation: the cells add up to its volume.
      Eigen::Matrix<double, 6, 6> e;
      const Vec6 v0 = to_vec(c->vertex(0)->point());
      for (int k = 1; k <= 6; ++k) e.col(k - 1) = to_vec(c->vertex(k)->point()) - v0;
      volume += std::abs(e.determinant()) / 720.0;
      continue;
    }
    // An infinite cell's six finite vertices form one (triangulated) hull facet.
    int m = 0;
    for (int k = 0; k <= 6; ++k) {
      if (!t.is_infinite(c->vertex(k))) p[m++] = to_vec(c->vertex(k)->point());
    }
    Vec6 normal;
    double offset;
    detail::hyperplane_through(p, normal, offset);
    heights.noalias() = w * normal;
    heights.array() -= offset;
    if (heights.maxCoeff() > support_tol) {
      if (heights.minCoeff() < -support_tol) continue;  // not a supporting plane: a garbage sliver plane
      normal = -normal;                                 // every wrench on the other side: the normal pointed inward
      offset = -offset;
    }
    ++kept;
    if (offset < nearest) {
      nearest = offset;
      nearest_normal = normal;
    }
  }
  out.volume = volume;
  out.num_facets = kept;
  if (inside && kept > 0) out.epsilon = std::max(0.0, nearest);
  out.force_closure = out.epsilon > force_closure_tolerance(scale);
  if (out.force_closure) out.worst_wrench = nearest_normal;
  return out;
}

}  // namespace sqgrasp
