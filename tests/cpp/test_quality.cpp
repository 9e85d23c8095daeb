// Grasp quality against hand-derived values (polytopes whose facets are known, a contact set whose hull
// is a linear image of the cross-polytope), degenerate sets, and Fast against Hull on random grasps.
// The wrenches themselves: test_wrench_space.cpp. The comparison with an independent library (qhull)
// and with GraspIt!'s own numbers: tests/python/test_quality.py.
#include <gtest/gtest.h>

#include "sqgrasp/quality.hpp"
#include "sqgrasp/superquadric.hpp"
#include "sqgrasp/wrench_space.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;
const QualityMethod kMethods[] = {QualityMethod::Fast, QualityMethod::Hull};

QualityResult quality(const Wrenches& w, QualityMethod m) {
  QualityOptions o;
  o.method = m;
  return wrench_space_quality(w, o);
}

Contact contact(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double mu) {
  Contact c;
  c.position = p;
  c.normal = n;
  c.mu = mu;
  return c;
}

// Random contacts on a random superellipsoid, normals into the object; R = |semi-axes|.
Contacts random_grasp(std::mt19937& rng, int k, double* r) {
  std::uniform_real_distribution<double> e(0.2, 1.8), a(0.5, 1.0), eta(-kPi / 2, kPi / 2), om(-kPi, kPi), mu(0.2, 1.0);
  const Superquadric sq(e(rng), e(rng), Eigen::Vector3d(a(rng), a(rng), a(rng)));
  *r = sq.semi_axes().norm();
  Contacts c;
  for (int i = 0; i < k; ++i) {
    const double t = eta(rng), w = om(rng);
    c.push_back(contact(sq.surface_point(t, w), -sq.normal(t, w), mu(rng)));
  }
  return c;
}

// Largest support value minus epsilon along the worst wrench: 0 when it is a supporting direction at
// distance epsilon (the definition of the nearest facet's normal).
double worst_wrench_gap(const Wrenches& w, const QualityResult& q) {
  return (w * q.worst_wrench).maxCoeff() - q.epsilon;
}
}  // namespace

TEST(Quality, BadWrenchesNameTheRow) {
  Wrenches bad = Wrenches::Zero(8, 6);
  bad(3, 2) = NAN;
  for (QualityMethod m : kMethods) {
    try {
      quality(bad, m);
      ADD_FAILURE() << "no exception";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("wrenches[3]"), std::string::npos) << e.what();
    }
  }
}

TEST(Quality, PolytopesWithKnownFacets) {
  // Cross-polytope conv(+-e_i): facets x . s = 1, s in {-1, 1}^6, so epsilon = 1/sqrt(6); volume 2^6/6!.
  Wrenches cross = Wrenches::Zero(12, 6);
  for (int i = 0; i < 6; ++i) {
    cross(2 * i, i) = 1.0;
    cross(2 * i + 1, i) = -1.0;
  }
  // Hypercube [-1, 1]^6: epsilon 1, volume 64.
  Wrenches cube(64, 6);
  for (int v = 0; v < 64; ++v)
    for (int i = 0; i < 6; ++i) cube(v, i) = (v >> i) & 1 ? 1.0 : -1.0;
  for (QualityMethod m : kMethods) {
    const QualityResult qc = quality(cross, m);
    EXPECT_NEAR(qc.epsilon, 1.0 / std::sqrt(6.0), 1e-12);
    EXPECT_NEAR(qc.volume, 64.0 / 720.0, 1e-12);
    EXPECT_TRUE(qc.force_closure);
    EXPECT_EQ(qc.rank, 6);
    EXPECT_NEAR(worst_wrench_gap(cross, qc), 0.0, 1e-12);
    EXPECT_NEAR(qc.worst_wrench.norm(), 1.0, 1e-12);
    const QualityResult qh = quality(cube, m);
    EXPECT_NEAR(qh.epsilon, 1.0, 1e-12);
    EXPECT_NEAR(qh.volume, 64.0, 1e-9);
    // Moved so that the origin lies on a facet, then outside: epsilon 0, volume unchanged.
    Wrenches on = cube, out = cube;
    on.col(2).array() += 1.0;
    out.col(4).array() += 1.5;
    EXPECT_NEAR(quality(on, m).epsilon, 0.0, 1e-12);  // on the boundary: rounding only
    EXPECT_FALSE(quality(on, m).force_closure);
    EXPECT_EQ(quality(out, m).epsilon, 0.0);
    EXPECT_NEAR(quality(out, m).volume, 64.0, 1e-9);
    EXPECT_EQ(quality(out, m).worst_wrench, Wrench::Zero());
    // Scaling the wrenches scales epsilon and volume (s^6).
    EXPECT_NEAR(quality(cross * 3.0, m).epsilon, 3.0 / std::sqrt(6.0), 1e-12);
    EXPECT_NEAR(quality(cross * 3.0, m).volume, 729.0 * 64.0 / 720.0, 1e-9);
  }
}

// Twelve frictionless contacts on a unit ball in antipodal pairs along six lines: three through the
// centre along the axes (wrenches +-[e_i, 0]) and three offset by h (wrenches +-[e_x, -b e_z],
// +-[e_y, -b e_x], +-[e_z, -b e_y], b = h / R). The hull is conv(+-u_i) = U (cross-polytope), so its
// facets are (U^-T s) . y = 1 and epsilon = 1 / max_s |U^-T s|. With U = [[I, I], [0, T]],
// T = -b P (P a permutation), U^-T s = [s1; -(1/b) P (s2 - s1)], whose largest norm^2 is 3 + 12/b^2
// (s2 = -s1). So epsilon = 1/sqrt(3 + 12/b^2) and the volume |det U| 2^6/6! = b^3 * 64/720.
// With h = 0.5 (R = 1): epsilon = 1/sqrt(51), volume = 1/90.
TEST(Quality, SixLinesOfFrictionlessContactsByHand) {
  const double h = 0.5;
  struct Line {
    Eigen::Vector3d dir, through;
  };
  const Line lines[] = {{{1, 0, 0}, {0, 0, 0}}, {{0, 1, 0}, {0, 0, 0}}, {{0, 0, 1}, {0, 0, 0}},
                        {{1, 0, 0}, {0, h, 0}}, {{0, 1, 0}, {0, 0, h}}, {{0, 0, 1}, {h, 0, 0}}};
  Contacts contacts;
  for (const Line& l : lines) {
    const double t = std::sqrt(1.0 - l.through.squaredNorm());        // where the line leaves the unit ball
    contacts.push_back(contact(l.through - t * l.dir, l.dir, 0.0));   // pushes along +dir
    contacts.push_back(contact(l.through + t * l.dir, -l.dir, 0.0));  // and back
  }
  const double b = h / 1.0;
  for (QualityMethod m : kMethods) {
    QualityOptions o;
    o.method = m;
    const QualityResult q = grasp_quality(contacts, Eigen::Vector3d::Zero(), 1.0, o);
    EXPECT_NEAR(q.epsilon, 1.0 / std::sqrt(3.0 + 12.0 / (b * b)), 1e-9);
    EXPECT_NEAR(q.epsilon, 1.0 / std::sqrt(51.0), 1e-9);
    EXPECT_NEAR(q.volume, 1.0 / 90.0, 1e-9);
    EXPECT_TRUE(q.force_closure);
  }
}

TEST(Quality, AnalyticGraspsOnASphere) {
  // Six frictionless contacts at +-x, +-y, +-z: forces only, no torque: rank 3, no force closure.
  Contacts six;
  for (int i = 0; i < 3; ++i) {
    const Eigen::Vector3d e = Eigen::Vector3d::Unit(i);
    six.push_back(contact(e, -e, 0.0));
    six.push_back(contact(-e, e, 0.0));
  }
  // Three contacts 120 degrees apart on the equator, mu 0.5: force closure.
  Contacts three;
  for (int j = 0; j < 3; ++j) {
    const double a = 2 * kPi * j / 3;
    const Eigen::Vector3d p(std::cos(a), std::sin(a), 0.0);
    three.push_back(contact(p, -p, 0.5));
  }
  for (QualityMethod m : kMethods) {
    QualityOptions o;
    o.method = m;
    const QualityResult q6 = grasp_quality(six, Eigen::Vector3d::Zero(), 1.0, o);
    EXPECT_EQ(q6.epsilon, 0.0);
    EXPECT_EQ(q6.volume, 0.0);
    EXPECT_FALSE(q6.force_closure);
    EXPECT_EQ(q6.rank, 3);
    const QualityResult q3 = grasp_quality(three, Eigen::Vector3d::Zero(), 1.0, o);
    EXPECT_GT(q3.epsilon, 1e-3);
    EXPECT_GT(q3.volume, 0.0);
    EXPECT_TRUE(q3.force_closure);
  }
  QualityOptions fast, hull;
  hull.method = QualityMethod::Hull;
  EXPECT_NEAR(grasp_quality(three, Eigen::Vector3d::Zero(), 1.0, fast).epsilon,
              grasp_quality(three, Eigen::Vector3d::Zero(), 1.0, hull).epsilon, 1e-9);
}

TEST(Quality, DegenerateSetsGiveZeroQuietly) {
  std::mt19937 rng(3);
  double r;
  const Contacts base = random_grasp(rng, 4, &r);
  std::vector<std::pair<std::string, Contacts>> sets;
  sets.push_back({"none", {}});
  sets.push_back({"one", {base[0]}});
  sets.push_back({"two", {base[0], base[1]}});  // rank 5: no moment about the contact line
  sets.push_back({"twice the same", {base[0], base[0], base[1], base[1]}});
  Contacts frictionless = base;
  for (Contact& c : frictionless) c.mu = 0.0;  // 4 wrenches
  sets.push_back({"frictionless", frictionless});
  Contacts planar;  // all forces in z = 0 and torques about z only: rank 3
  for (int j = 0; j < 5; ++j) {
    const double a = 2 * kPi * j / 5;
    planar.push_back(
        contact(Eigen::Vector3d(std::cos(a), std::sin(a), 0), -Eigen::Vector3d(std::cos(a), std::sin(a), 0), 0.0));
  }
  sets.push_back({"planar frictionless", planar});
  for (const auto& [name, c] : sets) {
    for (QualityMethod m : kMethods) {
      QualityOptions o;
      o.method = m;
      QualityResult q;
      ASSERT_NO_THROW(q = grasp_quality(c, Eigen::Vector3d::Zero(), r, o)) << name;
      EXPECT_EQ(q.epsilon, 0.0) << name;
      EXPECT_FALSE(q.force_closure) << name;
      EXPECT_TRUE(std::isfinite(q.volume)) << name;
      EXPECT_LT(q.rank, 6) << name;
    }
  }
  EXPECT_EQ(quality(Wrenches(0, 6), QualityMethod::Fast).rank, -1);
  EXPECT_EQ(quality(Wrenches::Zero(9, 6), QualityMethod::Fast).rank, 0);
  EXPECT_EQ(quality(Wrenches::Zero(9, 6), QualityMethod::Hull).rank, 0);
}

TEST(Quality, FastEqualsHullOnRandomGrasps) {
  std::mt19937 rng(11);
  int force_closure = 0;
  for (int trial = 0; trial < 150; ++trial) {
    double r;
    const Contacts c = random_grasp(rng, 2 + trial % 7, &r);
    QualityOptions fast, hull;
    hull.method = QualityMethod::Hull;
    const QualityResult f = grasp_quality(c, Eigen::Vector3d::Zero(), r, fast);
    const QualityResult h = grasp_quality(c, Eigen::Vector3d::Zero(), r, hull);
    ASSERT_NEAR(f.epsilon, h.epsilon, 1e-9) << trial;
    ASSERT_NEAR(f.volume, h.volume, 1e-9 * std::max(1.0, h.volume)) << trial;
    ASSERT_EQ(f.force_closure, h.force_closure) << trial;
    force_closure += f.force_closure;
    if (f.force_closure) {
      const Wrenches w = contact_wrenches(c, Eigen::Vector3d::Zero(), r);
      EXPECT_NEAR(worst_wrench_gap(w, f), 0.0, 1e-9) << trial;
      EXPECT_NEAR(worst_wrench_gap(w, h), 0.0, 1e-9) << trial;
    }
  }
  EXPECT_GT(force_closure, 30);  // the sets exercise both outcomes
  EXPECT_LT(force_closure, 140);
}

TEST(Quality, ThreadSafe) {
  std::mt19937 rng(5);
  std::vector<Contacts> grasps;
  std::vector<double> radii, serial;
  for (int i = 0; i < 40; ++i) {
    double r;
    grasps.push_back(random_grasp(rng, 3 + i % 5, &r));
    radii.push_back(r);
    serial.push_back(grasp_quality(grasps.back(), Eigen::Vector3d::Zero(), r).epsilon);
  }
  std::vector<double> a(grasps.size()), b(grasps.size());
  auto work = [&](std::vector<double>& out, int start) {
    for (std::size_t k = 0; k < grasps.size(); ++k) {
      const std::size_t i = (k + start) % grasps.size();
      out[i] = grasp_quality(grasps[i], Eigen::Vector3d::Zero(), radii[i]).epsilon;
    }
  };
  std::thread t1(work, std::ref(a), 0), t2(work, std::ref(b), 17);
  t1.join();
  t2.join();
  for (std::size_t i = 0; i < grasps.size(); ++i) {
    EXPECT_EQ(a[i], serial[i]);
    EXPECT_EQ(b[i], serial[i]);
  }
}

TEST(Quality, WorkspaceReuseGivesTheSameNumbers) {
  std::mt19937 rng(8);
  FastQualityWorkspace ws;
  for (int i = 0; i < 30; ++i) {
    double r;
    const Contacts c = random_grasp(rng, 2 + i % 7, &r);
    const Wrenches w = contact_wrenches(c, Eigen::Vector3d::Zero(), r);
    const QualityResult fresh = fast_quality(w, true);
    const QualityResult reused = fast_quality(w, true, ws);
    EXPECT_EQ(fresh.epsilon, reused.epsilon);
    EXPECT_EQ(fresh.volume, reused.volume);
  }
}
