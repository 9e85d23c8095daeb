// Mesh checks against hand-built cases: a cube, an open cube, a flipped cube.
#include <gtest/gtest.h>

#include "sqgrasp/mesh.hpp"

using namespace sqgrasp;

namespace {
TriangleMesh cube(double s) {
  TriangleMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << s * (i & 1), s * ((i >> 1) & 1), s * ((i >> 2) & 1);
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}
}  // namespace

TEST(Mesh, CubeIsClosedOutward) {
  const MeshReport r = check_mesh(cube(2.0));
  EXPECT_TRUE(r.ok()) << r.problem();
  EXPECT_NEAR(r.signed_volume, 8.0, 1e-12);
  EXPECT_EQ(r.euler_characteristic, 2);
  EXPECT_TRUE((surface_centroid(cube(2.0)) - Eigen::Vector3d(1, 1, 1)).norm() < 1e-12);
  EXPECT_NEAR(max_radius(cube(2.0), Eigen::Vector3d(1, 1, 1)), std::sqrt(3.0), 1e-12);
}

TEST(Mesh, DetectsOpenFlippedAndDegenerate) {
  TriangleMesh open = cube(1.0);
  open.faces.conservativeResize(11, 3);
  EXPECT_FALSE(check_mesh(open).closed);
  EXPECT_NE(check_mesh(open).problem(), "");

  TriangleMesh flipped = cube(1.0);
  flipped.faces.col(1).swap(flipped.faces.col(2));
  EXPECT_LT(check_mesh(flipped).signed_volume, 0.0);
  EXPECT_FALSE(check_mesh(flipped).ok());

  TriangleMesh one_flipped = cube(1.0);
  std::swap(one_flipped.faces(0, 1), one_flipped.faces(0, 2));
  EXPECT_FALSE(check_mesh(one_flipped).consistently_oriented);

  TriangleMesh degenerate = cube(1.0);
  degenerate.faces(0, 1) = degenerate.faces(0, 0);
  EXPECT_GT(check_mesh(degenerate).degenerate_faces, 0);

  TriangleMesh bad_index = cube(1.0);
  bad_index.faces(3, 2) = 99;
  EXPECT_FALSE(check_mesh(bad_index).indices_valid);

  TriangleMesh nan = cube(1.0);
  nan.vertices(0, 0) = std::nan("");
  EXPECT_FALSE(check_mesh(nan).ok());

  EXPECT_FALSE(check_mesh(TriangleMesh{}).ok());
}

TEST(Mesh, WindingNumberIsOneInsideZeroOutside) {
  const TriangleMesh c = cube(2.0);
  EXPECT_NEAR(winding_number(c.vertices, c.faces, Eigen::Vector3d(1.0, 1.0, 1.0)), 1.0, 1e-12);
  EXPECT_NEAR(winding_number(c.vertices, c.faces, Eigen::Vector3d(0.1, 1.9, 0.5)), 1.0, 1e-12);
  EXPECT_NEAR(winding_number(c.vertices, c.faces, Eigen::Vector3d(3.0, 1.0, 1.0)), 0.0, 1e-12);
  EXPECT_NEAR(winding_number(c.vertices, c.faces, Eigen::Vector3d(-50.0, 7.0, 2.0)), 0.0, 1e-12);
}
