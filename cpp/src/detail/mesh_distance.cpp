#include "detail/mesh_distance.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace sqgrasp::detail {

ConvexPart::ConvexPart(const TriangleMesh& mesh) {
  const Eigen::Index n = mesh.vertices.rows();
  x.resize(n);
  y.resize(n);
  z.resize(n);
  Eigen::AlignedBox3d box;
  for (Eigen::Index i = 0; i < n; ++i) {
    x[i] = mesh.vertices(i, 0);
    y[i] = mesh.vertices(i, 1);
    z[i] = mesh.vertices(i, 2);
    box.extend(Eigen::Vector3d(mesh.vertices.row(i).transpose()));
  }
  center = n > 0 ? Eigen::Vector3d(box.center()) : Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i)
    radius = std::max(radius, (Eigen::Vector3d(mesh.vertices.row(i).transpose()) - center).norm());
  if (n > 0) {
    box_center = box.center();
    box_half = 0.5 * box.sizes();
  }
}

void PosedPart::set(const ConvexPart& part, const Eigen::Isometry3d& pose) {
  const int n = part.size();
  x.resize(n);
  y.resize(n);
  z.resize(n);
  const Eigen::Matrix3d R = pose.linear();
  const Eigen::Vector3d t = pose.translation();
  lo.setConstant(std::numeric_limits<double>::infinity());
  hi.setConstant(-std::numeric_limits<double>::infinity());
  for (int i = 0; i < n; ++i) {
    const double px = part.x[i], py = part.y[i], pz = part.z[i];
    const double wx = R(0, 0) * px + R(0, 1) * py + R(0, 2) * pz + t.x();
    const double wy = R(1, 0) * px + R(1, 1) * py + R(1, 2) * pz + t.y();
    const double wz = R(2, 0) * px + R(2, 1) * py + R(2, 2) * pz + t.z();
    x[i] = wx;
    y[i] = wy;
    z[i] = wz;
    lo.x() = std::min(lo.x(), wx);
    lo.y() = std::min(lo.y(), wy);
    lo.z() = std::min(lo.z(), wz);
    hi.x() = std::max(hi.x(), wx);
    hi.y() = std::max(hi.y(), wy);
    hi.z() = std::max(hi.z(), wz);
  }
  center = pose * part.center;
  radius = part.radius;
  axes = R;
  obb_center = pose * part.box_center;
  obb_half = part.box_half;
  for (int k = 0; k < 3; ++k) {
    const double ax = axes(0, k), ay = axes(1, k), az = axes(2, k);
    const double c = ax * obb_center.x() + ay * obb_center.y() + az * obb_center.z();
    obb_lo[k] = c - obb_half[k];
    obb_hi[k] = c + obb_half[k];
  }
}

namespace {

// mm: how far a projection gap must exceed the best distance before a triangle is skipped unasked.
constexpr double kAxisSlack = 1e-9;

// Lower bounds on the distance from a posed part to anything inside a box (centre c, half sizes h):
// the distance between the box and the part's world box, and the distance between the box and the
// part's own (oriented) box, both with gaps measured along three orthogonal axes.
inline double box_lower_bound(const double* c, const double* h, const PosedPart& part, double enough) {
  double g2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double d = std::max(c[k] - h[k] - part.hi[k], part.lo[k] - c[k] - h[k]);
    if (d > 0.0) g2 += d * d;
  }
  if (g2 >= enough * enough) return std::sqrt(g2);  // already prunes: skip the oriented box
  double o2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double ax = part.axes(0, k), ay = part.axes(1, k), az = part.axes(2, k);
    const double proj =
        ax * (c[0] - part.obb_center.x()) + ay * (c[1] - part.obb_center.y()) + az * (c[2] - part.obb_center.z());
    const double ext = std::abs(ax) * h[0] + std::abs(ay) * h[1] + std::abs(az) * h[2] + part.obb_half[k];
    const double d = std::abs(proj) - ext;
    if (d > 0.0) o2 += d * d;
  }
  return std::sqrt(std::max(g2, o2));
}

// A separating direction u of a known pair (from the part toward the mesh) and the part's support
// value hp along it: a mesh point x with u.x - hp >= d is at least d from the part.
struct Slab {
  Eigen::Vector3d u = Eigen::Vector3d::Zero(), au = Eigen::Vector3d::Zero();
  double hp = 0.0;
  int ui = 0;  // the part's support vertex along u (GJK's starting vertex)
  bool valid = false;
  void set(const Eigen::Vector3d& unit, const PointSet& ps) {
    u = unit;
    au = u.cwiseAbs();
    ui = ps.support(u);
    hp = u.dot(ps.point(ui));
    valid = true;
  }
  // A lower bound of the distance from the part to a box (centre c, half sizes h), computed only as
  // far as needed to reach `enough` (which prunes it).
  double box_bound(const double* c, const double* h, const PosedPart& part, double enough) const {
    double s = -std::numeric_limits<double>::infinity();
    if (valid) {
      s = u.x() * c[0] + u.y() * c[1] + u.z() * c[2] - (au.x() * h[0] + au.y() * h[1] + au.z() * h[2]) - hp;
      if (s >= enough) return s;
    }
    return std::max(s, box_lower_bound(c, h, part, enough));
  }
};

}  // namespace

// The triangle's lowest vertex along u (its index in `tv`): the slab bound of the separating direction.
inline double lowest_along(const Eigen::Vector3d& u, const double* x, const double* y, const double* z, int& tv) {
  const double m0 = u.x() * x[0] + u.y() * y[0] + u.z() * z[0];
  const double m1 = u.x() * x[1] + u.y() * y[1] + u.z() * z[1];
  const double m2 = u.x() * x[2] + u.y() * y[2] + u.z() * z[2];
  double m = m0;
  tv = 0;
  if (m1 < m) {
    m = m1;
    tv = 1;
  }
  if (m2 < m) {
    m = m2;
    tv = 2;
  }
  return m;
}

// The triangle's highest projection on a.
inline double highest_along(const Eigen::Vector3d& a, const double* x, const double* y, const double* z) {
  return std::max({a.x() * x[0] + a.y() * y[0] + a.z() * z[0], a.x() * x[1] + a.y() * y[1] + a.z() * z[1],
                   a.x() * x[2] + a.y() * y[2] + a.z() * z[2]});
}

namespace {

// The directions the last few GJK runs of a query ended on, each with the part's lowest projection on
// it: a triangle's projection gap on one is a lower bound of its distance to the part, 3 products.
struct RecentAxes {
  static constexpr int kSize = 4;
  Eigen::Vector3d a[kSize];
  double part_min[kSize];
  int count = 0, next = 0;
  // Keeps the direction of r (from the triangle toward the part), if it has one; returns it unit.
  bool add(const GjkResult& r, const PointSet& part, Eigen::Vector3d& unit) {
    const double len = r.v.norm();
    if (!(len > 0.0) || !std::isfinite(len)) return false;
    unit = r.v / len;
    a[next] = unit;
    part_min[next] = part.min_along(unit);
    next = (next + 1) % kSize;
    count = std::min(count + 1, kSize);
    return true;
  }
  bool beyond(const double* x, const double* y, const double* z, double need) const {
    for (int k = 0; k < count; ++k)
      if (part_min[k] - highest_along(a[k], x, y, z) >= need) return true;
    return false;
  }
};

}  // namespace

// What a projection gap must exceed the bound by before a triangle is skipped: 1e-9 mm plus 1e-14 of
// the coordinates' magnitude, against rounding errors near 1e-16 of it (in the gap and in GJK).
double TriangleBvh::axis_slack(const PosedPart& part) const {
  double scale = 0.0;
  for (int k = 0; k < 3; ++k)
    scale = std::max({scale, std::abs(part.lo[k]), std::abs(part.hi[k]), std::abs(nodes_[0].c[k]) + nodes_[0].h[k]});
  return kAxisSlack + 1e-14 * scale;
}

TriangleBvh::TriangleBvh(const TriangleMesh& mesh, int leaf_size) {
  const int n = static_cast<int>(mesh.faces.rows());
  std::vector<Tri> tris(n);
  std::vector<Eigen::Vector3d> centers(n);
  for (int f = 0; f < n; ++f) {
    Tri& t = tris[f];
    for (int k = 0; k < 3; ++k) {
      const auto v = mesh.vertices.row(mesh.faces(f, k));
      t.x[k] = v(0);
      t.y[k] = v(1);
      t.z[k] = v(2);
    }
    t.face = f;
    Eigen::Vector3d n = (Eigen::Vector3d(t.x[1], t.y[1], t.z[1]) - Eigen::Vector3d(t.x[0], t.y[0], t.z[0]))
                            .cross(Eigen::Vector3d(t.x[2], t.y[2], t.z[2]) - Eigen::Vector3d(t.x[0], t.y[0], t.z[0]));
    if (n.norm() > 0.0) n.normalize();
    for (int k = 0; k < 3; ++k) t.n[k] = n[k];
    centers[f] = Eigen::Vector3d(t.x[0] + t.x[1] + t.x[2], t.y[0] + t.y[1] + t.y[2], t.z[0] + t.z[1] + t.z[2]) / 3.0;
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  if (n == 0) return;
  nodes_.reserve(2 * static_cast<size_t>(n));
  nodes_.emplace_back();
  build(0, n, order, centers, tris, std::max(1, leaf_size));
  tris_.resize(n);
  for (int i = 0; i < n; ++i) tris_[i] = tris[order[i]];
}

void TriangleBvh::build(int begin, int end, std::vector<int>& order, const std::vector<Eigen::Vector3d>& centers,
                        const std::vector<Tri>& tris, int leaf_size) {
  // Iterative over an explicit work list: node id and its triangle range.
  struct Work {
    int id, begin, end;
  };
  std::vector<Work> work{{0, begin, end}};
  while (!work.empty()) {
    const Work w = work.back();
    work.pop_back();
    Eigen::AlignedBox3d box, cbox;
    for (int i = w.begin; i < w.end; ++i) {
      const Tri& t = tris[order[i]];
      for (int k = 0; k < 3; ++k) box.extend(Eigen::Vector3d(t.x[k], t.y[k], t.z[k]));
      cbox.extend(centers[order[i]]);
    }
    Node& node = nodes_[w.id];
    const Eigen::Vector3d c = box.center(), h = 0.5 * box.sizes();
    for (int k = 0; k < 3; ++k) {
      node.c[k] = c[k];
      node.h[k] = h[k];
    }
    if (w.end - w.begin <= leaf_size) {
      node.first = w.begin;
      node.count = w.end - w.begin;
      continue;
    }
    int axis;
    cbox.sizes().maxCoeff(&axis);
    const int mid = (w.begin + w.end) / 2;
    std::nth_element(order.begin() + w.begin, order.begin() + mid, order.begin() + w.end,
                     [&](int a, int b) { return centers[a][axis] < centers[b][axis]; });
    const int left = static_cast<int>(nodes_.size());
    nodes_[w.id].first = left;
    nodes_[w.id].count = 0;
    nodes_.emplace_back();
    nodes_.emplace_back();
    work.push_back({left + 1, mid, w.end});
    work.push_back({left, w.begin, mid});
  }
}

size_t TriangleBvh::memory_bytes() const { return nodes_.capacity() * sizeof(Node) + tris_.capacity() * sizeof(Tri); }

// Whether a lower bound on the distance from a posed part to a triangle reaches `bound`: the gaps
// between the triangle's and the part's oriented box's projections on the box's three axes (combined,
// as they are orthogonal), or the gap between the box and the triangle's plane. The plane gap needs
// 3 products per axis, the projections 9, so it is tried first; either one reaching the bound is the
// same decision as their maximum reaching it.
bool TriangleBvh::triangle_beyond(const Tri& t, const PosedPart& part, double bound) {
  double rn = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double ax = part.axes(0, k), ay = part.axes(1, k), az = part.axes(2, k);
    rn += std::abs(ax * t.n[0] + ay * t.n[1] + az * t.n[2]) * part.obb_half[k];
  }
  const double s = t.n[0] * (part.obb_center.x() - t.x[0]) + t.n[1] * (part.obb_center.y() - t.y[0]) +
                   t.n[2] * (part.obb_center.z() - t.z[0]);
  if (std::abs(s) - rn >= bound) return true;
  double g2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double ax = part.axes(0, k), ay = part.axes(1, k), az = part.axes(2, k);
    const double p0 = ax * t.x[0] + ay * t.y[0] + az * t.z[0];
    const double p1 = ax * t.x[1] + ay * t.y[1] + az * t.z[1];
    const double p2 = ax * t.x[2] + ay * t.y[2] + az * t.z[2];
    const double d = std::max(std::min({p0, p1, p2}) - part.obb_hi[k], part.obb_lo[k] - std::max({p0, p1, p2}));
    if (d > 0.0) g2 += d * d;
  }
  return std::sqrt(g2) >= bound;
}

bool TriangleBvh::nearest(const PosedPart& part, PartWarmStart& warm, MeshHit& hit, DistanceStats* stats) const {
  const int n = static_cast<int>(tris_.size());
  if (n == 0 || part.x.empty()) return false;
  const PointSet ps = part.points();
  bool improved = false;
  auto tri_points = [&](int i) {
    const Tri& t = tris_[i];
    return PointSet{t.x, t.y, t.z, 3};
  };

  // The separating direction of the best pair seen for this part: every point of the mesh beyond
  // u.x = hp + best is too far.
  Slab slab;
  slab.ui = warm.part_vertex < ps.n ? warm.part_vertex : 0;
  auto set_slab = [&](const GjkResult& r) {
    const Eigen::Vector3d d = r.pb - r.pa;
    const double dn = d.norm();
    if (!r.overlap && dn > 0.0) slab.set(d / dn, ps);
  };
  auto record = [&](const GjkResult& r, int i) {
    hit.distance = r.distance;
    hit.on_part = r.pa;
    hit.on_mesh = r.pb;
    hit.face = tris_[i].face;
    hit.overlap = r.overlap;
    warm.triangle = i;
    warm.part_vertex = r.ia;
    warm.simplex = r.simplex;
    improved = true;
  };
  auto count_gjk = [&](const GjkResult& r) {
    if (stats) {
      ++stats->gjk_calls;
      stats->gjk_iterations += r.iterations;
    }
  };

  // Lossless skips before GJK: the gap between a triangle's and the part's projections on any unit
  // direction is a lower bound of their distance. A triangle whose gap on a known direction exceeds
  // the best by more than rounding can account for (axis_slack) is farther than the best; GJK's
  // distance is never below the true one by more than rounding either, so GJK on it would end cut or
  // without improving, and skipping it changes nothing (the same hits, in the same order). Directions
  // tried: those the last few GJK runs of this query ended on (nearby triangles), and the one this
  // triangle's own GJK ended on in an earlier query of the part.
  const double slack = axis_slack(part);
  RecentAxes recent;
  auto remember_axis = [&](int i, const GjkResult& r) {
    Eigen::Vector3d a;
    if (!recent.add(r, ps, a)) return;
    auto& e = warm.axes[i % PartWarmStart::kAxes];
    e.triangle = i;
    e.x = a.x();
    e.y = a.y();
    e.z = a.z();
    e.simplex = r.simplex;
  };
  // `own`: the triangle's entry in the part's direction cache, or null.
  auto known_farther = [&](const Tri& t, const PartWarmStart::Axis* own) {
    const double need = hit.distance + slack;
    if (recent.beyond(t.x, t.y, t.z, need)) return true;
    if (!own) return false;
    const Eigen::Vector3d a(own->x, own->y, own->z);
    return ps.min_along(a) - highest_along(a, t.x, t.y, t.z) >= need;
  };

  int checked = -1;
  if (warm.triangle >= 0 && warm.triangle < n) {
    checked = warm.triangle;
    const GjkResult r = gjk_distance(ps, tri_points(checked), warm.simplex, slab.ui, 0);
    count_gjk(r);
    remember_axis(checked, r);
    if (r.distance < hit.distance) {
      record(r, checked);
      if (r.overlap) return true;
    }
    set_slab(r);
  }

  auto node_lb = [&](const Node& nd, double enough) { return slab.box_bound(nd.c, nd.h, part, enough); };

  struct Item {
    int node;
    double lb;
  };
  Item stack[256];
  int top = 0;
  stack[top++] = {0, node_lb(nodes_[0], hit.distance)};
  while (top > 0) {
    const Item item = stack[--top];
    if (item.lb >= hit.distance) continue;
    const Node& nd = nodes_[item.node];
    if (stats) ++stats->nodes;
    if (nd.count > 0) {
      for (int i = nd.first; i < nd.first + nd.count; ++i) {
        if (i == checked) continue;
        const Tri& t = tris_[i];
        int tv = 0;
        if (slab.valid) {
          const double m = lowest_along(slab.u, t.x, t.y, t.z, tv);
          if (m - slab.hp >= hit.distance) continue;
        }
        if (triangle_beyond(t, part, hit.distance)) continue;
        const auto& e = warm.axes[i % PartWarmStart::kAxes];
        const PartWarmStart::Axis* own = e.triangle == i ? &e : nullptr;
        if (known_farther(t, own)) continue;
        if (stats) ++stats->triangles;
        const GjkResult r =
            gjk_distance(ps, tri_points(i), own ? own->simplex : GjkSimplex{}, slab.ui, tv, hit.distance);
        count_gjk(r);
        remember_axis(i, r);
        if (r.cut || !(r.distance < hit.distance)) continue;
        record(r, i);
        if (r.overlap) return true;
        set_slab(r);
      }
      continue;
    }
    const int l = nd.first, r = nd.first + 1;
    const double ll = node_lb(nodes_[l], hit.distance), lr = node_lb(nodes_[r], hit.distance);
    // Nearer child on top of the stack, so it is searched first.
    const bool left_first = ll <= lr;
    const Item near = left_first ? Item{l, ll} : Item{r, lr};
    const Item far = left_first ? Item{r, lr} : Item{l, ll};
    // The tree is balanced (median splits), so its depth is at most log2(n) + 1 <= 32 and the stack,
    // which holds at most one entry per level plus one, cannot overflow.
    if (far.lb < hit.distance) stack[top++] = far;
    if (near.lb < hit.distance) stack[top++] = near;
  }
  return improved;
}

void TriangleBvh::within(const PosedPart& part, double reach, std::vector<int>& faces, const MeshHit* hint) const {
  if (tris_.empty() || part.x.empty()) return;
  const PointSet ps = part.points();
  Slab slab;
  if (hint && !hint->overlap && hint->distance > 0.0 && std::isfinite(hint->distance))
    slab.set((hint->on_mesh - hint->on_part) / hint->distance, ps);
  auto node_lb = [&](const Node& nd, double enough) { return slab.box_bound(nd.c, nd.h, part, enough); };
  const double slack = axis_slack(part);
  RecentAxes recent;
  int stack[256];
  int top = 0;
  if (node_lb(nodes_[0], reach) < reach) stack[top++] = 0;
  while (top > 0) {
    const Node& nd = nodes_[stack[--top]];
    if (nd.count > 0) {
      for (int i = nd.first; i < nd.first + nd.count; ++i) {
        const Tri& t = tris_[i];
        int tv = 0;
        if (slab.valid) {
          const double m = lowest_along(slab.u, t.x, t.y, t.z, tv);
          if (m - slab.hp >= reach) continue;
        }
        // As in nearest(): a triangle the direction of a recent GJK run proves beyond reach (with
        // slack far above rounding) would end cut or at >= reach, so it is skipped unasked.
        if (recent.beyond(t.x, t.y, t.z, reach + slack)) continue;
        const GjkResult r = gjk_distance(ps, PointSet{t.x, t.y, t.z, 3}, slab.ui, tv, reach);
        if (!r.cut && r.distance < reach) faces.push_back(t.face);
        Eigen::Vector3d a;
        recent.add(r, ps, a);
      }
      continue;
    }
    // Depth is at most log2(n) + 1, so the stack (one entry per level plus one) cannot overflow.
    if (node_lb(nodes_[nd.first + 1], reach) < reach) stack[top++] = nd.first + 1;
    if (node_lb(nodes_[nd.first], reach) < reach) stack[top++] = nd.first;
  }
}

}  // namespace sqgrasp::detail
