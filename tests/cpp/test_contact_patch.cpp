// The contact reduction (GraspIt!'s duplicate merge and 2-D hull per normal group) on hand-built
// feature pairs, and the patch thinning behind the volume's cost bound (quality.hpp), against
// analytic answers: a flat patch gives exactly its polygon's corners; grasp_quality's thinned volume
// is a lower bound of the whole set's and its epsilon that of every contact.
#include <gtest/gtest.h>

#include "detail/contact_patch.hpp"
#include "sqgrasp/quality.hpp"

#include <cmath>
#include <vector>

using namespace sqgrasp;
using detail::RawContact;

namespace {
constexpr double kPi = 3.14159265358979323846;

// The feature pairs of a hand face resting `gap` above a regular k-gon (radius r, in z = 0) that is
// split into a fan of k triangles: every rim corner (vertex on face), and points on every spoke and
// inside (edge crossings), all at the same gap, as a parallel face gives them.
std::vector<RawContact> resting_on_polygon(int k, double r, double gap, bool one_face = false) {
  std::vector<RawContact> raw;
  const Eigen::Vector3d up(0, 0, 1);
  auto add = [&](const Eigen::Vector3d& p, int face) {
    raw.push_back({p, p + gap * up, gap, up, one_face ? 0 : face});
  };
  for (int i = 0; i < k; ++i) {
    const double a = 2 * kPi * i / k;
    const Eigen::Vector3d corner(r * std::cos(a), r * std::sin(a), 0.0);
    add(corner, i);
    for (double t : {0.2, 0.5, 0.8, 0.93}) add(t * corner, i);  // on the spoke
    const double b = 2 * kPi * (i + 0.5) / k;
    add(Eigen::Vector3d(0.8 * r * std::cos(b), 0.8 * r * std::sin(b), 0.0), i);  // inside the fan triangle (k >= 6)
  }
  return raw;
}

Contact contact(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double mu, int link) {
  Contact c;
  c.position = p;
  c.normal = n.normalized();
  c.mu = mu;
  c.link = link;
  return c;
}
}  // namespace

TEST(ContactPatch, FlatPolygonOfSeveralFacesGivesExactlyItsCorners) {
  // 12 corners 5.2 mm apart (over the 3 mm merge radius): all 12, and nothing else. Without the
  // hull-first step the spoke point 0.93 r (0.7 mm inside a corner, earlier by position for half
  // the corners) took the corner's place in the merge.
  for (int k : {6, 12}) {
    const auto out = detail::reduce_contacts(resting_on_polygon(k, 10.0, 0.1), 3.0);
    ASSERT_EQ(static_cast<int>(out.size()), k);
    for (const auto& c : out) {
      EXPECT_NEAR(c.position.head<2>().norm(), 10.0, 1e-12);
      EXPECT_NEAR(c.normal.z(), -1.0, 1e-12);
      EXPECT_DOUBLE_EQ(c.gap, 0.1);
    }
  }
}

TEST(ContactPatch, CurvedPatchesKeepGraspItsOrder) {
  // (Single flat faces keep it too: the tester's baseline, tests/python/test_tester_equivalence.py.)
  // Distinct gaps (a curved patch): the deepest point of each 3 mm cluster survives.
  std::vector<RawContact> curved;
  const Eigen::Vector3d up(0, 0, 1);
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d p(0.5 * i, 0.0, 0.0);
    const double gap = 0.05 + 0.01 * i;
    curved.push_back({p, p + gap * up, gap, up, i});
  }
  const auto out = detail::reduce_contacts(curved, 3.0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].position, Eigen::Vector3d::Zero());
}

TEST(ContactPatch, ThinningDropsOnlyFlatPatchCornersLeastAreaFirst) {
  // A 40-gon patch (link 0) plus three single contacts: limit 10 keeps the three and 7 corners of
  // the 40-gon, spread round it (the kept polygon holds most of the area: a regular 7-gon has 87 %).
  Contacts c;
  for (int i = 0; i < 40; ++i) {
    const double a = 2 * kPi * i / 40;
    c.push_back(contact({30 * std::cos(a), 30 * std::sin(a), 50.0}, {0, 0, -1}, 0.2, 0));
  }
  c.push_back(contact({60, 0, 0}, {-1, 0, 0}, 1.0, 3));
  c.push_back(contact({-60, 10, 0}, {1, -0.1, 0}, 1.0, 6));
  c.push_back(contact({0, -60, -20}, {0, 1, 0.3}, 1.0, 8));
  EXPECT_EQ(detail::thin_patches(c, 0).size(), c.size());
  EXPECT_EQ(detail::thin_patches(c, 50).size(), c.size());
  const std::vector<int> keep = detail::thin_patches(c, 10);
  ASSERT_EQ(keep.size(), 10u);
  for (int i : {40, 41, 42}) EXPECT_NE(std::find(keep.begin(), keep.end(), i), keep.end());
  double area = 0.0;  // the kept corners in order round the circle (indices increase with the angle)
  for (int k = 0; k < 7; ++k) {
    const Eigen::Vector3d a = c[keep[k]].position, b = c[keep[(k + 1) % 7]].position;
    area += 0.5 * (a.x() * b.y() - a.y() * b.x());
  }
  EXPECT_GT(area, 0.8 * kPi * 30 * 30);
  // Points inside a patch go first, before any corner.
  Contacts inner = c;
  inner.push_back(contact({1, 2, 50.0}, {0, 0, -1}, 0.2, 0));
  const std::vector<int> k2 = detail::thin_patches(inner, static_cast<int>(c.size()));
  EXPECT_EQ(k2.size(), c.size());
  EXPECT_EQ(std::find(k2.begin(), k2.end(), static_cast<int>(c.size())), k2.end());
  // Only triangles and single contacts left: nothing more is dropped.
  EXPECT_EQ(detail::thin_patches(c, 2).size(), 6u);
}

TEST(ContactPatch, GraspQualityBoundsTheVolumeAndKeepsEpsilonExact) {
  // A 33-corner patch under a palm (mu 0.2) and three fingertips (mu 1): force closure.
  Contacts c;
  for (int i = 0; i < 33; ++i) {
    const double a = 2 * kPi * i / 33;
    c.push_back(contact({40 * std::cos(a), 40 * std::sin(a), 60.0}, {0, 0, -1}, 0.2, 0));
  }
  for (int i = 0; i < 3; ++i) {
    const double a = 2 * kPi * i / 3 + 0.3;
    const Eigen::Vector3d p(40 * std::cos(a), 40 * std::sin(a), -20.0);
    c.push_back(contact(p, -Eigen::Vector3d(p.x(), p.y(), 0.0), 1.0, 3 + 2 * i));
  }
  const Eigen::Vector3d center = Eigen::Vector3d::Zero();
  const double radius = 72.0;
  QualityOptions bounded;  // the defaults: 16 contacts, joggle above 64 wrenches
  QualityOptions unbounded;
  unbounded.volume_max_contacts = 0;
  const QualityResult b = grasp_quality(c, center, radius, bounded);
  const QualityResult u = grasp_quality(c, center, radius, unbounded);
  const QualityResult exact = hull_quality(contact_wrenches(c, center, radius, 8));  // CGAL
  ASSERT_TRUE(exact.force_closure);
  EXPECT_EQ(b.volume_contacts, 16);
  EXPECT_EQ(u.volume_contacts, 36);
  EXPECT_EQ(b.epsilon, u.epsilon);
  EXPECT_NEAR(b.epsilon, exact.epsilon, 1e-9);
  EXPECT_NEAR(u.volume, exact.volume, 1e-6 * exact.volume);
  EXPECT_LE(b.volume, exact.volume * (1 + 1e-6));
  EXPECT_GE(b.volume, 0.97 * exact.volume);
  EXPECT_EQ(b.method, QualityMethod::Fast);
  // The raw wrench-set entry points stay exact (no joggle, no thinning).
  const QualityResult w = fast_quality(contact_wrenches(c, center, radius, 8), true);
  EXPECT_EQ(w.volume_joggle, 0.0);
  EXPECT_NEAR(w.volume, exact.volume, 1e-9 * exact.volume);
}
