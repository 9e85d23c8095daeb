#include "detail/contact_patch.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <tuple>

namespace sqgrasp::detail {

namespace {
// A value on a 1e-9 mm grid (for orderings that must not depend on rounding noise).
double grid(double v) { return std::nearbyint(v * 1e9); }

// Andrew's monotone chain; points whose turn is within `tol` (mm^2) of straight are dropped, so a
// collinear set collapses to its two end points.
std::vector<int> hull_2d(const std::vector<Eigen::Vector2d>& pts, double tol) {
  std::vector<int> idx(pts.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = static_cast<int>(i);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) {
    const double ax = grid(pts[a].x()), ay = grid(pts[a].y()), bx = grid(pts[b].x()), by = grid(pts[b].y());
    return std::tie(ax, ay, pts[a].x(), pts[a].y()) < std::tie(bx, by, pts[b].x(), pts[b].y());
  });
  if (idx.size() < 3) return idx;
  auto cross = [&](int o, int a, int b) {
    const Eigen::Vector2d u = pts[a] - pts[o], v = pts[b] - pts[o];
    return u.x() * v.y() - u.y() * v.x();
  };
  std::vector<int> h(2 * idx.size());
  size_t k = 0;
  for (size_t i = 0; i < idx.size(); ++i) {
    while (k >= 2 && cross(h[k - 2], h[k - 1], idx[i]) <= tol) --k;
    h[k++] = idx[i];
  }
  for (size_t i = idx.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(h[k - 2], h[k - 1], idx[i]) <= tol) --k;
    h[k++] = idx[i];
  }
  h.resize(k > 1 ? k - 1 : k);
  return h;
}
}  // namespace

std::vector<PatchContact> reduce_contacts(std::vector<RawContact> raw, double merge_distance) {
  // Deterministic order: smallest gap first, ties by position. Gaps and coordinates are compared on
  // a 1e-9 mm grid first, so values equal up to rounding (a face resting on a face gives many feature
  // pairs with the same gap) are ordered by position, not by their last bits: which of them survives
  // the merge must not depend on rounding noise in the pose.
  std::sort(raw.begin(), raw.end(), [](const RawContact& a, const RawContact& b) {
    const double qa[4] = {grid(a.gap), grid(a.on_object.x()), grid(a.on_object.y()), grid(a.on_object.z())};
    const double qb[4] = {grid(b.gap), grid(b.on_object.x()), grid(b.on_object.y()), grid(b.on_object.z())};
    return std::tie(qa[0], qa[1], qa[2], qa[3], a.gap, a.on_object.x(), a.on_object.y(), a.on_object.z()) <
           std::tie(qb[0], qb[1], qb[2], qb[3], b.gap, b.on_object.x(), b.on_object.y(), b.on_object.z());
  });
  const double r2 = merge_distance * merge_distance;
  std::vector<PatchContact> kept;
  std::vector<Eigen::Vector3d> kept_hand;
  for (const RawContact& c : raw) {
    bool duplicate = false;
    for (size_t k = 0; k < kept.size() && !duplicate; ++k)
      duplicate = (kept[k].position - c.on_object).squaredNorm() < r2 && (kept_hand[k] - c.on_hand).squaredNorm() < r2;
    if (duplicate) continue;
    PatchContact p;
    p.position = c.on_object;
    p.gap = c.gap;
    // The separation direction, as GraspIt! takes it: from the hand's point to the object's, i.e. the
    // direction the hand pushes. At a vanishing gap it is undefined; the object's face normal is the limit.
    const Eigen::Vector3d sep = c.on_object - c.on_hand;
    p.normal = c.gap > 1e-9 ? Eigen::Vector3d(sep / sep.norm()) : Eigen::Vector3d(-c.face_normal);
    kept.push_back(p);
    kept_hand.push_back(c.on_hand);
  }

  // Group by normal, then keep each group's hull corners.
  std::vector<std::vector<int>> groups;
  for (size_t i = 0; i < kept.size(); ++i) {
    bool placed = false;
    for (auto& g : groups) {
      if (kept[g[0]].normal.dot(kept[i].normal) > 1.0 - 1e-3) {
        bool same = false;
        for (int j : g) same = same || (kept[j].position - kept[i].position).squaredNorm() < 0.1;
        if (!same) g.push_back(static_cast<int>(i));
        placed = true;
        break;
      }
    }
    if (!placed) groups.push_back({static_cast<int>(i)});
  }
  std::vector<PatchContact> out;
  for (const auto& g : groups) {
    if (g.size() < 3) {
      for (int j : g) out.push_back(kept[j]);
      continue;
    }
    const Eigen::Vector3d n = kept[g[0]].normal;
    const Eigen::Vector3d t1 = n.unitOrthogonal(), t2 = n.cross(t1);
    std::vector<Eigen::Vector2d> pts;
    for (int j : g) pts.emplace_back(kept[j].position.dot(t1), kept[j].position.dot(t2));
    for (int h : hull_2d(pts, 0.1)) out.push_back(kept[g[h]]);
  }
  return out;
}

}  // namespace sqgrasp::detail
