// Primitive meshes: closed, outward, convex, the volumes and extents they should have; bad input.
#include <gtest/gtest.h>

#include "sqgrasp/primitives.hpp"

#include <cmath>
#include <stdexcept>

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;

void expect_solid(const TriangleMesh& m) {
  const MeshReport r = check_mesh(m);
  EXPECT_TRUE(r.ok()) << r.problem();
  EXPECT_EQ(r.euler_characteristic, 2);
  EXPECT_TRUE(is_convex(m, 1e-9));
}
}  // namespace

TEST(Primitives, Box) {
  const TriangleMesh m = box_mesh({-1, -2, -3}, {1, 2, 3});
  expect_solid(m);
  EXPECT_EQ(m.faces.rows(), 12);
  EXPECT_NEAR(signed_volume(m), 2 * 4 * 6, 1e-12);
  EXPECT_THROW(box_mesh({0, 0, 0}, {1, 0, 1}), std::invalid_argument);
}

TEST(Primitives, PrismAlongEachAxisEitherWinding) {
  const Polygon2 tri = {{0, 0}, {2, 0}, {0, 1}};  // area 1
  const Polygon2 cw = {{0, 0}, {0, 1}, {2, 0}};
  for (int axis = 0; axis < 3; ++axis) {
    for (const Polygon2* p : {&tri, &cw}) {
      const TriangleMesh m = prism_mesh(axis, *p, -1.0, 2.0);
      expect_solid(m);
      EXPECT_NEAR(signed_volume(m), 3.0, 1e-12);
      EXPECT_NEAR(m.vertices.col(axis).minCoeff(), -1.0, 0.0);
      EXPECT_NEAR(m.vertices.col(axis).maxCoeff(), 2.0, 0.0);
      // (u, v) = the next two axes in cyclic order: u spans [0, 2].
      EXPECT_NEAR(m.vertices.col((axis + 1) % 3).maxCoeff(), 2.0, 0.0);
      EXPECT_NEAR(m.vertices.col((axis + 2) % 3).maxCoeff(), 1.0, 0.0);
    }
  }
}

TEST(Primitives, PrismDropsCollinearAndRepeatedCorners) {
  const Polygon2 p = {{0, 0}, {1, 0}, {1, 0}, {2, 0}, {2, 2}, {0, 2}, {0, 0}};
  const TriangleMesh m = prism_mesh(2, p, 0, 1);
  expect_solid(m);
  EXPECT_EQ(m.vertices.rows(), 8);
}

TEST(Primitives, RejectsNonConvexAndDegenerate) {
  const Polygon2 dent = {{0, 0}, {2, 0}, {1, 0.5}, {2, 2}, {0, 2}};
  EXPECT_THROW(prism_mesh(2, dent, 0, 1), std::invalid_argument);
  Polygon2 star;  // a pentagram turns left everywhere but goes round twice
  for (int i = 0; i < 5; ++i) star.emplace_back(std::cos(4 * kPi * i / 5), std::sin(4 * kPi * i / 5));
  EXPECT_THROW(prism_mesh(2, star, 0, 1), std::invalid_argument);
  EXPECT_THROW(prism_mesh(2, {{0, 0}, {1, 1}, {2, 2}}, 0, 1), std::invalid_argument);
  EXPECT_THROW(prism_mesh(2, {{0, 0}, {1, 0}, {0, 1}}, 1, 1), std::invalid_argument);
  EXPECT_THROW(prism_mesh(3, {{0, 0}, {1, 0}, {0, 1}}, 0, 1), std::invalid_argument);
  EXPECT_THROW(regular_polygon({0, 0}, -1, 8), std::invalid_argument);
  EXPECT_THROW(regular_polygon({0, 0}, 1, 2), std::invalid_argument);
}

TEST(Primitives, ClippedCylinderIsConvexWithAFlatCut) {
  const Polygon2 circle = regular_polygon({0, 0}, 44.5, 32);
  const Polygon2 cut = clip_polygon(circle, -INFINITY, INFINITY, -26.5, 26.5);
  const TriangleMesh m = prism_mesh(2, cut, -34.5, 0.0);
  expect_solid(m);
  EXPECT_DOUBLE_EQ(m.vertices.col(1).maxCoeff(), 26.5);
  EXPECT_DOUBLE_EQ(m.vertices.col(1).minCoeff(), -26.5);
  EXPECT_DOUBLE_EQ(m.vertices.col(0).maxCoeff(), 44.5);
  // Half cylinder: the cut through the centre keeps the two corners at +-90 degrees.
  const Polygon2 half = clip_polygon(regular_polygon({0, 0}, 1.0, 24), 0.0, INFINITY, -INFINITY, INFINITY);
  const TriangleMesh h = prism_mesh(2, half, 0, 1);
  expect_solid(h);
  EXPECT_NEAR(h.vertices.col(1).maxCoeff(), 1.0, 1e-12);
  EXPECT_NEAR(h.vertices.col(0).minCoeff(), 0.0, 0.0);
  // The inscribed 24-gon half: area = 12 * 0.5 * sin(15 deg).
  EXPECT_NEAR(signed_volume(h), 6.0 * std::sin(kPi / 12), 1e-12);
  EXPECT_TRUE(clip_polygon(circle, 50, 60, -INFINITY, INFINITY).empty());
}

TEST(Primitives, ConcatenateAndConvexity) {
  const TriangleMesh a = box_mesh({0, 0, 0}, {1, 1, 1});
  const TriangleMesh b = box_mesh({2, 0, 0}, {3, 1, 1});
  const TriangleMesh both = concatenate({a, b});
  EXPECT_TRUE(check_mesh(both).ok());
  EXPECT_NEAR(signed_volume(both), 2.0, 1e-12);
  EXPECT_FALSE(is_convex(both));  // two separate boxes are not one convex piece
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.rotate(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  t.translation() << 5, -3, 2;
  const TriangleMesh moved = transformed(a, t);
  EXPECT_TRUE(is_convex(moved, 1e-9));
  EXPECT_NEAR(signed_volume(moved), 1.0, 1e-12);
}
