#include "detail/contact_patch.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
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
  // The separation direction, as GraspIt! takes it: from the hand's point to the object's, i.e. the
  // direction the hand pushes. At a vanishing gap it is undefined; the object's face normal is the limit.
  std::vector<Eigen::Vector3d> normal(raw.size());
  for (size_t i = 0; i < raw.size(); ++i) {
    const Eigen::Vector3d sep = raw[i].on_object - raw[i].on_hand;
    normal[i] = raw[i].gap > 1e-9 ? Eigen::Vector3d(sep / sep.norm()) : Eigen::Vector3d(-raw[i].face_normal);
  }

  // A face resting on a flat region of the object: every feature pair of the patch (vertex on face,
  // edge crossing edge) has the same gap, so "the smaller gap is kept" cannot choose, and the merge
  // below would keep whichever comes first by position, often a point inside the patch or on its rim
  // between two corners, and drop the corner within the merge radius of it: the patch shrank (a
  // 12-section cap of radius 10 mm under the palm kept 8 of its 12 corners). So within each run of
  // equal gaps (1e-9 mm) and one normal group, the points off the run's 2-D hull go before the merge,
  // as the final reduction would drop them anyway, when the run lies on two or more coplanar object
  // faces (a flat region of a CAD mesh: a cap's fan, a box side). Left as they were: curved patches
  // (distinct gaps, runs of one: the deepest point of a cluster survives, GraspIt!'s order) and a
  // single flat triangle (a faceted curved mesh; the tester's baseline holds such grasps, where the
  // same mechanism can drop a corner), and points coincident with a hull point (the same point found
  // by several feature tests: the one first in order stays its representative).
  std::vector<char> inside(raw.size(), 0);
  for (size_t b = 0; b < raw.size();) {
    size_t e = b + 1;
    while (e < raw.size() && raw[e].gap - raw[e - 1].gap <= 1e-9) ++e;
    if (e - b >= 3) {
      std::vector<std::vector<size_t>> groups;
      for (size_t i = b; i < e; ++i) {
        bool placed = false;
        for (auto& g : groups) {
          if (normal[g[0]].dot(normal[i]) > 1.0 - 1e-3) {
            g.push_back(i);
            placed = true;
            break;
          }
        }
        if (!placed) groups.push_back({i});
      }
      for (const auto& g : groups) {
        if (g.size() < 3) continue;
        // Two different faces with one normal among the run's (a rim point may come from a side face,
        // so every pair counts, not only pairs with the first).
        bool several_faces = false;
        std::vector<size_t> seen;  // one member per distinct face
        for (size_t k = 0; k < g.size() && !several_faces; ++k) {
          const RawContact& c = raw[g[k]];
          if (c.face < 0) continue;
          bool known = false;
          for (size_t j : seen) {
            if (raw[j].face == c.face) {
              known = true;
            } else if (raw[j].face_normal.dot(c.face_normal) > 1.0 - 1e-12) {
              several_faces = true;
            }
          }
          if (!known) seen.push_back(g[k]);
        }
        if (!several_faces) continue;
        const Eigen::Vector3d t1 = normal[g[0]].unitOrthogonal(), t2 = normal[g[0]].cross(t1);
        std::vector<Eigen::Vector2d> pts;
        for (size_t i : g) pts.emplace_back(raw[i].on_object.dot(t1), raw[i].on_object.dot(t2));
        std::vector<char> on_hull(g.size(), 0);
        const std::vector<int> h = hull_2d(pts, 0.1);
        for (int k : h) on_hull[k] = 1;
        for (size_t k = 0; k < g.size(); ++k) {
          bool at_corner = on_hull[k];
          for (size_t j = 0; j < h.size() && !at_corner; ++j) at_corner = (pts[k] - pts[h[j]]).squaredNorm() < 1e-12;
          inside[g[k]] = !at_corner;
        }
      }
    }
    b = e;
  }

  const double r2 = merge_distance * merge_distance;
  std::vector<PatchContact> kept;
  std::vector<Eigen::Vector3d> kept_hand;
  for (size_t i = 0; i < raw.size(); ++i) {
    if (inside[i]) continue;
    const RawContact& c = raw[i];
    bool duplicate = false;
    for (size_t k = 0; k < kept.size() && !duplicate; ++k)
      duplicate = (kept[k].position - c.on_object).squaredNorm() < r2 && (kept_hand[k] - c.on_hand).squaredNorm() < r2;
    if (duplicate) continue;
    PatchContact p;
    p.position = c.on_object;
    p.gap = c.gap;
    p.normal = normal[i];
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

std::vector<int> thin_patches(const Contacts& contacts, int limit) {
  const int n = static_cast<int>(contacts.size());
  std::vector<int> all(static_cast<std::size_t>(n));
  std::iota(all.begin(), all.end(), 0);
  if (limit <= 0 || n <= limit) return all;

  // The patches, as reduce_contacts groups them (same link and mu, normal within 1e-3 of the first).
  struct Patch {
    std::vector<int> members;         // contact indices, increasing
    std::vector<Eigen::Vector2d> uv;  // in the patch plane, per contact index (only members used)
  };
  std::vector<Patch> patches;
  for (int i = 0; i < n; ++i) {
    const Contact& c = contacts[i];
    bool placed = false;
    for (Patch& p : patches) {
      const Contact& f = contacts[p.members[0]];
      if (f.link == c.link && f.mu == c.mu && f.normal.dot(c.normal) > 1.0 - 1e-3) {
        p.members.push_back(i);
        placed = true;
        break;
      }
    }
    if (!placed) patches.push_back({{i}, {}});
  }
  for (Patch& p : patches) {
    const Eigen::Vector3d nrm = contacts[p.members[0]].normal.normalized();
    const Eigen::Vector3d t1 = nrm.unitOrthogonal(), t2 = nrm.cross(t1);
    p.uv.resize(static_cast<std::size_t>(n));
    for (int i : p.members) p.uv[i] = {contacts[i].position.dot(t1), contacts[i].position.dot(t2)};
  }

  int count = n;
  while (count > limit) {
    // The largest patch with more than a triangle loses one point.
    Patch* big = nullptr;
    for (Patch& p : patches)
      if (p.members.size() > 3 && (!big || p.members.size() > big->members.size())) big = &p;
    if (!big) break;  // only triangles, segments and single contacts left: nothing flat to thin
    std::vector<Eigen::Vector2d> pts;
    for (int i : big->members) pts.push_back(big->uv[i]);
    // Tolerance 0: only exactly collinear points are dropped from the hull, so a point off it lies
    // strictly inside (or on an edge) and its loss shrinks nothing.
    const std::vector<int> h = hull_2d(pts, 0.0);
    std::vector<char> on_hull(pts.size(), 0);
    for (int k : h) on_hull[k] = 1;
    int drop = -1;
    for (std::size_t k = 0; k < pts.size() && drop < 0; ++k)
      if (!on_hull[k]) drop = static_cast<int>(k);
    if (drop < 0) {
      // Visvalingam's rule on the (convex, counter-clockwise) hull: the corner spanning the smallest
      // triangle with its neighbours; ties to the lower contact index (members are increasing).
      double best = std::numeric_limits<double>::infinity();
      const int m = static_cast<int>(h.size());
      for (int k = 0; k < m; ++k) {
        const Eigen::Vector2d a = pts[h[(k + m - 1) % m]], b = pts[h[k]], c = pts[h[(k + 1) % m]];
        const Eigen::Vector2d u = b - a, v = c - a;
        const double area = 0.5 * std::abs(u.x() * v.y() - u.y() * v.x());
        if (area < best || (area == best && h[k] < drop)) {
          best = area;
          drop = h[k];
        }
      }
    }
    big->members.erase(big->members.begin() + drop);
    --count;
  }
  std::vector<int> keep;
  for (const Patch& p : patches) keep.insert(keep.end(), p.members.begin(), p.members.end());
  std::sort(keep.begin(), keep.end());
  return keep;
}

}  // namespace sqgrasp::detail
