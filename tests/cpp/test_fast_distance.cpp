// The exact convex-part distance (detail/gjk, detail/mesh_distance) against FCL's mesh-mesh distance
// and against brute force over the 15 triangle features: every Barrett part and link at >= 20,000
// random poses against superquadric meshes (e1, e2 in {0.2, 0.3, 1.0, 1.7}) and a bumpy non-convex
// sphere, near-touching (gaps 1e-4 to 1 mm), overlapping and far; GJK between convex parts against
// FCL and brute force; exact cases with parallel faces and edges.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <thread>
#include <vector>

#include "detail/fcl_geometry.hpp"
#include "detail/gjk.hpp"
#include "detail/mesh_distance.hpp"
#include "detail/proximity.hpp"
#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/hand.hpp"
#include "sqgrasp/primitives.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;
using detail::ConvexPart;
using detail::MeshHit;
using detail::PartWarmStart;
using detail::PosedPart;

namespace {

constexpr double kTol = 1e-9;  // mm, or relative for larger distances
bool close_enough(double a, double b) { return std::abs(a - b) <= kTol * std::max(1.0, std::abs(b)); }

const HandModel& barrett() {
  static const HandModel hand = HandModel::barrett();
  return hand;
}

TriangleMesh bumpy_sphere(int res) {
  TriangleMesh m = Superquadric(1.0, 1.0).mesh(res);
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i) {
    const Eigen::Vector3d v = m.vertices.row(i);
    const double r = v.norm(), theta = std::acos(std::clamp(v.z() / r, -1.0, 1.0)), phi = std::atan2(v.y(), v.x());
    m.vertices.row(i) = (v * (1.0 + 0.08 * std::sin(5 * theta) * std::cos(4 * phi))).transpose();
  }
  return m;
}

struct Object {
  std::string name;
  TriangleMesh mesh;
  std::shared_ptr<detail::Bvh> fcl;
  detail::TriangleBvh tree;
};

const std::vector<Object>& objects() {
  static const std::vector<Object> objs = [] {
    std::vector<Object> v;
    auto add = [&](std::string name, TriangleMesh m) {
      Object o;
      o.name = std::move(name);
      o.mesh = std::move(m);
      o.fcl = detail::make_bvh(o.mesh);
      o.tree = detail::TriangleBvh(o.mesh);
      v.push_back(std::move(o));
    };
    add("sq 0.3 0.3", Superquadric(0.3, 0.3).mesh(25));
    add("sq 1.0 1.0", Superquadric(1.0, 1.0).mesh(25));
    add("sq 1.7 1.7", Superquadric(1.7, 1.7).mesh(25));
    add("sq 1.0 0.2", Superquadric(1.0, 0.2).mesh(25));
    add("sq 0.2 1.7", Superquadric(0.2, 1.7).mesh(25));
    add("bumpy", bumpy_sphere(25));
    return v;
  }();
  return objs;
}

Eigen::Isometry3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> N(0.0, 1.0);
  Eigen::Quaterniond q(N(rng), N(rng), N(rng), N(rng));
  q.normalize();
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  return T;
}

// The smallest distance over a link's parts, the way the tester takes it.
MeshHit link_hit(const std::vector<ConvexPart>& parts, const Eigen::Isometry3d& pose, const detail::TriangleBvh& tree,
                 std::vector<PartWarmStart>* warm = nullptr) {
  MeshHit hit;
  std::vector<PartWarmStart> local(parts.size());
  for (size_t p = 0; p < parts.size(); ++p) {
    PosedPart pp;
    pp.set(parts[p], pose);
    tree.nearest(pp, warm ? (*warm)[p] : local[p], hit);
    if (hit.overlap) break;
  }
  return hit;
}

double fcl_distance(const detail::Bvh& a, const Eigen::Isometry3d& pa, const detail::Bvh& b,
                    Eigen::Vector3d* on_a = nullptr, Eigen::Vector3d* on_b = nullptr) {
  const auto r = detail::distance(a, pa, b, Eigen::Isometry3d::Identity());
  if (on_a) *on_a = r.point_a;
  if (on_b) *on_b = r.point_b;
  return r.distance;
}

// Brute force: min over triangle pairs of the 15 feature distances (exact for disjoint triangles).
double brute_triangle_triangle(const Eigen::Vector3d* P, const Eigen::Vector3d* Q) {
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    best = std::min(best, (detail::closest_point_on_triangle(P[k], Q[0], Q[1], Q[2]) - P[k]).norm());
    best = std::min(best, (detail::closest_point_on_triangle(Q[k], P[0], P[1], P[2]) - Q[k]).norm());
  }
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d c1, c2;
      best = std::min(best,
                      std::sqrt(detail::closest_points_segments(P[i], P[(i + 1) % 3], Q[k], Q[(k + 1) % 3], c1, c2)));
    }
  return best;
}

double brute_mesh_mesh(const TriangleMesh& a, const Eigen::Isometry3d& pa, const TriangleMesh& b) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < a.faces.rows(); ++f) {
    Eigen::Vector3d P[3];
    for (int k = 0; k < 3; ++k) P[k] = pa * Eigen::Vector3d(a.vertices.row(a.faces(f, k)).transpose());
    for (Eigen::Index g = 0; g < b.faces.rows(); ++g) {
      Eigen::Vector3d Q[3];
      for (int k = 0; k < 3; ++k) Q[k] = b.vertices.row(b.faces(g, k)).transpose();
      best = std::min(best, brute_triangle_triangle(P, Q));
    }
  }
  return best;
}

bool overlaps_fcl(const detail::Bvh& a, const Eigen::Isometry3d& pa, const detail::Bvh& b) {
  return detail::overlap(a, pa, b, Eigen::Isometry3d::Identity());
}

// A point inside a convex part (every face plane), to 1e-9.
bool inside_convex(const TriangleMesh& part, const Eigen::Isometry3d& pose, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = pose.inverse() * p;
  for (Eigen::Index f = 0; f < part.faces.rows(); ++f) {
    const Eigen::Vector3d a = part.vertices.row(part.faces(f, 0)), b = part.vertices.row(part.faces(f, 1)),
                          c = part.vertices.row(part.faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    if (n.dot(q - a) > 1e-9) return false;
  }
  return true;
}

double point_triangle(const TriangleMesh& m, int f, const Eigen::Vector3d& p) {
  const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)),
                        c = m.vertices.row(m.faces(f, 2));
  return (detail::closest_point_on_triangle(p, a, b, c) - p).norm();
}

// A pose of `mesh` (in its frame) near the object: random orientation, placed along a random
// direction, then slid along the measured separating direction to a target gap (the real gap then
// is near it; FCL's value is what is compared). kind 0: near-touching, 1: overlapping, 2: far.
Eigen::Isometry3d sample_pose(std::mt19937_64& rng, const ConvexPart& shape_sphere,
                              const std::vector<ConvexPart>& parts, const Object& obj, int kind) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0.0, 1.0);
  Eigen::Isometry3d T = random_rotation(rng);
  Eigen::Vector3d dir(N(rng), N(rng), N(rng));
  dir.normalize();
  T.translation() = dir * (110.0 + shape_sphere.radius) - T.linear() * shape_sphere.center;
  const MeshHit h = link_hit(parts, T, obj.tree);
  if (!(h.distance > 0.0) || h.overlap) return T;
  const Eigen::Vector3d u = (h.on_mesh - h.on_part) / h.distance;
  double target;
  if (kind == 0)
    target = std::pow(10.0, -4.0 + 4.0 * U(rng));  // 1e-4 .. 1 mm
  else if (kind == 1)
    target = -std::pow(10.0, -3.0 + 4.0 * U(rng));  // 1e-3 .. 10 mm deep
  else
    target = 5.0 + 100.0 * U(rng);
  T.translation() += (h.distance - target) * u;
  return T;
}

struct Stats {
  int compared = 0, near = 0, overlapping = 0, far = 0;
  double max_err = 0.0;
};

// One geometry (a part, or a link as its parts) against every object at n poses.
Stats check_against_fcl(const TriangleMesh& mesh, const std::vector<ConvexPart>& parts, const std::string& what, int n,
                        unsigned seed, const std::vector<TriangleMesh>* part_meshes) {
  std::mt19937_64 rng(seed);
  const auto bvh = detail::make_bvh(mesh);
  const ConvexPart whole(mesh);
  Stats st;
  for (int i = 0; i < n; ++i) {
    const Object& obj = objects()[i % objects().size()];
    const int kind = i % 5 == 0 ? 1 : (i % 5 == 1 ? 2 : 0);
    const Eigen::Isometry3d T = sample_pose(rng, whole, parts, obj, kind);
    const MeshHit mine = link_hit(parts, T, obj.tree);
    const bool fcl_overlap = overlaps_fcl(*bvh, T, *obj.fcl);
    if (fcl_overlap) {
      // A surface crossing: the solid parts meet the object.
      EXPECT_TRUE(mine.overlap) << what << " vs " << obj.name << " pose " << i;
      ++st.overlapping;
      continue;
    }
    const double ref = fcl_distance(*bvh, T, *obj.fcl);
    if (mine.overlap) {
      // No surface crossing but overlap: a triangle of the object lies wholly inside a part.
      bool inside = false;
      const Eigen::Vector3d p = mine.on_mesh;
      for (const TriangleMesh& pm : *part_meshes) inside = inside || inside_convex(pm, T, p);
      EXPECT_TRUE(inside) << what << " vs " << obj.name << " pose " << i << ": overlap reported, FCL distance " << ref;
      ++st.overlapping;
      continue;
    }
    ++st.compared;
    (ref < 1.0 ? st.near : st.far)++;
    const double err = std::abs(mine.distance - ref);
    st.max_err = std::max(st.max_err, err / std::max(1.0, ref));
    EXPECT_TRUE(close_enough(mine.distance, ref)) << what << " vs " << obj.name << " pose " << i << ": "
                                                  << mine.distance << " vs FCL " << ref << " (diff " << err << ")";
    // Witness points: as far apart as the distance, on the object face named, inside a part.
    EXPECT_NEAR((mine.on_part - mine.on_mesh).norm(), mine.distance, 1e-9 * std::max(1.0, ref));
    EXPECT_LT(point_triangle(obj.mesh, mine.face, mine.on_mesh), 1e-9 * std::max(1.0, ref));
    bool in_part = false;
    for (const TriangleMesh& pm : *part_meshes) in_part = in_part || inside_convex(pm, T, mine.on_part);
    EXPECT_TRUE(in_part) << what << " pose " << i;
  }
  return st;
}

std::vector<std::pair<std::string, int>> distinct_links() {
  // palm, one knuckle, one proximal, one distal (the other fingers are copies)
  const HandModel& h = barrett();
  std::vector<std::pair<std::string, int>> out;
  for (const char* name : {"palm", "finger1_knuckle", "finger1_proximal", "finger1_distal"})
    out.emplace_back(name, h.link_index(name));
  return out;
}

}  // namespace

TEST(Gjk, ParallelFacesAndEdgesExact) {
  // Two unit cubes (as vertex lists), the second shifted by 1 + g along x and by offsets along y, z
  // that keep the faces overlapping, touching along an edge or at a corner; then both rotated.
  std::vector<double> x, y, z;
  for (int i = 0; i < 8; ++i) {
    x.push_back(i & 1);
    y.push_back((i >> 1) & 1);
    z.push_back((i >> 2) & 1);
  }
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const double g = std::pow(10.0, -6.0 + 7.0 * U(rng));
    const double oy = trial % 3 == 0 ? 0.0 : (trial % 3 == 1 ? 1.0 : U(rng) * 1.8 - 0.9);
    const double oz = trial % 4 == 0 ? 0.0 : U(rng) * 1.8 - 0.9;
    const Eigen::Isometry3d R = random_rotation(rng);
    std::vector<double> ax(8), ay(8), az(8), bx(8), by(8), bz(8);
    for (int i = 0; i < 8; ++i) {
      const Eigen::Vector3d a = R * Eigen::Vector3d(x[i] * 10, y[i] * 10, z[i] * 10);
      const Eigen::Vector3d b = R * Eigen::Vector3d((x[i] + 1 + g / 10) * 10, (y[i] + oy) * 10, (z[i] + oz) * 10);
      ax[i] = a.x();
      ay[i] = a.y();
      az[i] = a.z();
      bx[i] = b.x();
      by[i] = b.y();
      bz[i] = b.z();
    }
    const detail::PointSet A{ax.data(), ay.data(), az.data(), 8}, B{bx.data(), by.data(), bz.data(), 8};
    const auto r = detail::gjk_distance(A, B);
    // With |oy| or |oz| = 1 the cubes meet along an edge or a corner at distance g; otherwise faces.
    EXPECT_FALSE(r.overlap);
    EXPECT_NEAR(r.distance, g, 1e-12 * 10) << "trial " << trial;
    EXPECT_NEAR((r.pa - r.pb).norm(), r.distance, 1e-12 * 10);
  }
}

TEST(Gjk, OverlapAndTouching) {
  std::vector<double> x, y, z;
  for (int i = 0; i < 8; ++i) {
    x.push_back((i & 1) * 10.0);
    y.push_back(((i >> 1) & 1) * 10.0);
    z.push_back(((i >> 2) & 1) * 10.0);
  }
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 2000; ++trial) {
    // The second cube shifted by less than its size in every axis (overlap), or exactly by its size
    // in x (touching faces).
    const bool touch = trial % 2 == 0;
    const Eigen::Vector3d s(touch ? 10.0 : 9.99 * U(rng), 9.9 * U(rng), 9.9 * U(rng));
    std::vector<double> bx(8), by(8), bz(8);
    for (int i = 0; i < 8; ++i) {
      bx[i] = x[i] + s.x();
      by[i] = y[i] + s.y();
      bz[i] = z[i] + s.z();
    }
    const detail::PointSet A{x.data(), y.data(), z.data(), 8}, B{bx.data(), by.data(), bz.data(), 8};
    const auto r = detail::gjk_distance(A, B);
    EXPECT_LE(r.distance, 1e-12) << trial;
    if (!touch) EXPECT_TRUE(r.overlap) << trial;
  }
}

TEST(Gjk, BarrettPartsAgainstFclAndBruteForce) {
  // Every pair of distinct Barrett parts at random relative poses (near, far): GJK on the vertex
  // lists equals FCL's mesh distance, and brute force over triangle features on a subset.
  const HandModel& h = barrett();
  std::vector<TriangleMesh> parts;
  for (const auto& [name, b] : distinct_links())
    for (const TriangleMesh& p : h.links()[b].parts) parts.push_back(p);
  std::vector<std::shared_ptr<detail::Bvh>> bvhs;
  std::vector<ConvexPart> cps;
  for (const auto& p : parts) {
    bvhs.push_back(detail::make_bvh(p));
    cps.emplace_back(p);
  }
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int compared = 0, brute = 0;
  double max_err = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const int i = trial % parts.size(), j = (trial / parts.size()) % parts.size();
    Eigen::Isometry3d Ta = random_rotation(rng), Tb = random_rotation(rng);
    Ta.translation().setZero();
    std::normal_distribution<double> N(0, 1);
    Eigen::Vector3d dir(N(rng), N(rng), N(rng));
    dir.normalize();
    Tb.translation() = Ta * cps[i].center - Tb.linear() * cps[j].center + dir * (cps[i].radius + cps[j].radius + 1.0);
    PosedPart A, B;
    A.set(cps[i], Ta);
    B.set(cps[j], Tb);
    auto r0 = detail::gjk_distance(A.points(), B.points());
    // Slide to a target gap along the separating direction.
    const double target = trial % 4 == 0 ? 5 + 50 * U(rng) : std::pow(10.0, -4.0 + 4.0 * U(rng));
    if (!r0.overlap && r0.distance > 0) Tb.translation() -= (r0.distance - target) * (r0.pb - r0.pa) / r0.distance;
    B.set(cps[j], Tb);
    const auto r = detail::gjk_distance(A.points(), B.points());
    fcl::CollisionRequestd creq;
    fcl::CollisionResultd cres;
    fcl::collide(bvhs[i].get(), Ta, bvhs[j].get(), Tb, creq, cres);
    if (cres.isCollision()) {
      EXPECT_TRUE(r.overlap) << trial;
      continue;
    }
    if (r.overlap) continue;  // one part wholly inside the other would be the only way; not sampled here
    fcl::DistanceRequestd dreq(true);
    fcl::DistanceResultd dres;
    fcl::distance(bvhs[i].get(), Ta, bvhs[j].get(), Tb, dreq, dres);
    ++compared;
    max_err = std::max(max_err, std::abs(r.distance - dres.min_distance) / std::max(1.0, dres.min_distance));
    EXPECT_TRUE(close_enough(r.distance, dres.min_distance))
        << trial << ": " << r.distance << " vs " << dres.min_distance;
    EXPECT_NEAR((r.pa - r.pb).norm(), r.distance, 1e-9);
    if (trial % 40 == 0) {
      ++brute;
      // Brute force over triangle pairs, both meshes posed: B's mesh moved into A's... frame-free
      // by posing both in the world.
      TriangleMesh bw = parts[j];
      for (Eigen::Index v = 0; v < bw.vertices.rows(); ++v)
        bw.vertices.row(v) = (Tb * Eigen::Vector3d(bw.vertices.row(v).transpose())).transpose();
      const double bf = brute_mesh_mesh(parts[i], Ta, bw);
      EXPECT_TRUE(close_enough(r.distance, bf)) << trial << ": " << r.distance << " vs brute " << bf;
    }
  }
  EXPECT_GT(compared, 15000);
  EXPECT_GT(brute, 300);
  RecordProperty("max_relative_error", std::to_string(max_err));
  std::printf("convex-convex: %d compared with FCL, %d with brute force, max error %.3g\n", compared, brute, max_err);
}

TEST(Gjk, WarmSimplexStartGivesTheColdDistance) {
  // A run started from the simplex an earlier run ended on (at another pose: small and large moves, a
  // part against a triangle as the distance queries do, and part against part) ends at the same
  // distance as a cold start, and a cut happens only when the distance reaches the cutoff.
  const HandModel& h = barrett();
  std::vector<ConvexPart> cps;
  for (const auto& [name, b] : distinct_links())
    for (const TriangleMesh& p : h.links()[b].parts) cps.emplace_back(p);
  std::vector<double> tx{0.0, 12.0, 3.0}, ty{0.0, 1.0, 9.0}, tz{0.0, 0.5, -0.5};
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> N(0, 1);
  int warm_starts = 0, cuts = 0;
  long warm_iterations = 0, cold_iterations = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    const ConvexPart& cp = cps[trial % cps.size()];
    const bool triangle = trial % 2 == 0;
    const ConvexPart& other = cps[(trial / 2 + 3) % cps.size()];
    Eigen::Isometry3d T = random_rotation(rng);
    Eigen::Vector3d dir(N(rng), N(rng), N(rng));
    dir.normalize();
    const double far = cp.radius + (triangle ? 12.0 : other.radius) + 0.5 + 20.0 * U(rng);
    T.translation() = dir * far - T.linear() * cp.center;
    PosedPart A, B;
    A.set(cp, T);
    B.set(other, Eigen::Isometry3d::Identity());
    const detail::PointSet tri{tx.data(), ty.data(), tz.data(), 3};
    const detail::PointSet Bs = triangle ? tri : B.points();
    const auto first = detail::gjk_distance(A.points(), Bs);
    if (first.overlap) continue;
    // Move A: a small step (what the sweeps do between queries) or a large one.
    const double step = trial % 5 == 0 ? 5.0 : 0.05 * U(rng);
    Eigen::Isometry3d M = Eigen::Isometry3d::Identity();
    M.rotate(Eigen::AngleAxisd(step * 0.05 * N(rng), Eigen::Vector3d(N(rng), N(rng), N(rng)).normalized()));
    M.translation() = step * Eigen::Vector3d(N(rng), N(rng), N(rng));
    A.set(cp, M * T);
    const double cutoff =
        trial % 3 == 0 ? std::max(0.0, first.distance + (U(rng) - 0.5)) : std::numeric_limits<double>::infinity();
    const auto cold = detail::gjk_distance(A.points(), Bs, 0, 0, std::numeric_limits<double>::infinity());
    const auto warm = detail::gjk_distance(A.points(), Bs, first.simplex, first.ia, first.ib, cutoff);
    ++warm_starts;
    warm_iterations += warm.iterations;
    cold_iterations += cold.iterations;
    if (cold.overlap) {
      EXPECT_TRUE(warm.overlap || warm.distance <= 1e-9) << trial;
      continue;
    }
    if (warm.cut) {
      ++cuts;
      EXPECT_GE(cold.distance, cutoff - 1e-9) << trial;
      EXPECT_LE(warm.distance, cold.distance + 1e-9) << trial;  // the cut's value is a lower bound
      continue;
    }
    EXPECT_NEAR(warm.distance, cold.distance, 1e-12 * std::max(1.0, cold.distance)) << trial;
    EXPECT_NEAR((warm.pa - warm.pb).norm(), warm.distance, 1e-9) << trial;
  }
  EXPECT_GT(warm_starts, 15000);
  EXPECT_GT(cuts, 500);
  std::printf("warm simplex starts: %d (%d cut), iterations %.2f warm against %.2f cold\n", warm_starts, cuts,
              double(warm_iterations) / warm_starts, double(cold_iterations) / warm_starts);
}

TEST(MeshDistance, EveryBarrettPartAgainstFcl) {
  const HandModel& h = barrett();
  unsigned seed = 100;
  for (const auto& [name, b] : distinct_links()) {
    const auto& parts = h.links()[b].parts;
    for (size_t p = 0; p < parts.size(); ++p) {
      const std::vector<ConvexPart> one{ConvexPart(parts[p])};
      const std::vector<TriangleMesh> pm{parts[p]};
      const std::string what = name + " part " + std::to_string(p);
      const Stats st = check_against_fcl(parts[p], one, what, 20000, seed++, &pm);
      std::printf("%-22s %5d compared (%5d near < 1 mm, %5d far), %5d overlapping, max error %.3g\n", what.c_str(),
                  st.compared, st.near, st.far, st.overlapping, st.max_err);
      EXPECT_GT(st.compared, 12000) << what;
      EXPECT_GT(st.near, 8000) << what;
      EXPECT_GT(st.overlapping, 2000) << what;
    }
  }
}

TEST(MeshDistance, EveryBarrettLinkAgainstFcl) {
  const HandModel& h = barrett();
  unsigned seed = 200;
  for (const auto& [name, b] : distinct_links()) {
    const LinkModel& link = h.links()[b];
    std::vector<ConvexPart> parts;
    for (const auto& p : link.parts) parts.emplace_back(p);
    const Stats st = check_against_fcl(link.mesh, parts, name, 20000, seed++, &link.parts);
    std::printf("%-22s %5d compared (%5d near < 1 mm, %5d far), %5d overlapping, max error %.3g\n", name.c_str(),
                st.compared, st.near, st.far, st.overlapping, st.max_err);
    EXPECT_GT(st.compared, 12000) << name;
  }
}

TEST(MeshDistance, BruteForceOnASubset) {
  // Independent of FCL: the 15-feature minimum over all triangle pairs (distal link vs the bumpy sphere
  // and the boxy superquadric), at near-touching poses.
  const HandModel& h = barrett();
  const LinkModel& distal = h.links()[h.link_index("finger1_distal")];
  const std::vector<ConvexPart> parts{ConvexPart(distal.parts[0])};
  std::mt19937_64 rng(77);
  int n = 0;
  for (int i = 0; i < 120; ++i) {
    const Object& obj = objects()[i % 2 == 0 ? 5 : 0];
    const Eigen::Isometry3d T = sample_pose(rng, parts[0], parts, obj, 0);
    const MeshHit mine = link_hit(parts, T, obj.tree);
    if (mine.overlap) continue;
    const double bf = brute_mesh_mesh(distal.mesh, T, obj.mesh);
    EXPECT_TRUE(close_enough(mine.distance, bf)) << i << ": " << mine.distance << " vs brute " << bf;
    ++n;
  }
  EXPECT_GT(n, 100);
}

TEST(MeshDistance, WarmStartsGiveTheSameDistances) {
  // A part sweeping in small steps (the tester's use): with the warm start carried along, the same
  // distances as cold queries.
  const HandModel& h = barrett();
  const LinkModel& palm = h.links()[0];
  std::vector<ConvexPart> parts;
  for (const auto& p : palm.parts) parts.emplace_back(p);
  std::mt19937_64 rng(9);
  for (const Object& obj : objects()) {
    Eigen::Isometry3d T = random_rotation(rng);
    T.translation() = T.linear() * Eigen::Vector3d(0, 0, -200);  // palm face looking at the object
    std::vector<PartWarmStart> warm(parts.size());
    for (int s = 0; s < 400; ++s) {
      T.translation() += T.linear() * Eigen::Vector3d(0.3, -0.2, 0.5);
      T.linear() = T.linear() * Eigen::AngleAxisd(0.002, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
      const MeshHit w = link_hit(parts, T, obj.tree, &warm);
      const MeshHit c = link_hit(parts, T, obj.tree);
      EXPECT_EQ(w.overlap, c.overlap);
      if (!c.overlap) EXPECT_TRUE(close_enough(w.distance, c.distance)) << obj.name << " step " << s;
      if (c.overlap) break;
    }
  }
}

TEST(MeshDistance, LargeMeshAndThreads) {
  // A 100k-triangle mesh: the same answers as FCL, and from two threads at once (the tree is const).
  const TriangleMesh big = Superquadric(0.3, 1.0).mesh(224);
  ASSERT_GT(big.faces.rows(), 99000);
  const detail::TriangleBvh tree(big);
  const auto fcl = detail::make_bvh(big);
  const HandModel& h = barrett();
  const LinkModel& prox = h.links()[h.link_index("finger1_proximal")];
  const std::vector<ConvexPart> parts{ConvexPart(prox.parts[0])};
  std::mt19937_64 rng(21);
  std::vector<Eigen::Isometry3d> poses;
  Object o;
  o.mesh = big;
  o.fcl = fcl;
  o.tree = tree;
  for (int i = 0; i < 200; ++i) poses.push_back(sample_pose(rng, parts[0], parts, o, i % 3 == 2 ? 2 : 0));
  std::vector<double> a(poses.size()), b(poses.size());
  auto work = [&](std::vector<double>& out) {
    for (size_t i = 0; i < poses.size(); ++i) {
      const MeshHit hit = link_hit(parts, poses[i], tree);
      out[i] = hit.overlap ? 0.0 : hit.distance;
    }
  };
  std::thread t1(work, std::ref(a)), t2(work, std::ref(b));
  t1.join();
  t2.join();
  const auto pbvh = detail::make_bvh(prox.mesh);
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ(a[i], b[i]);
    if (overlaps_fcl(*pbvh, poses[i], *fcl)) continue;
    const double ref = fcl_distance(*pbvh, poses[i], *fcl);
    EXPECT_TRUE(close_enough(a[i], ref)) << i << ": " << a[i] << " vs " << ref;
  }
}
