// GraspObject's centre of mass and torque scale: GraspIt!'s defaults, or given.
#include <gtest/gtest.h>

#include <stdexcept>

#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;

TEST(GraspObject, DefaultCentreAndRadiusAreGraspItsAndGivenOnesAreKept) {
  const TriangleMesh m = Superquadric(1.0, 0.3).mesh(25);
  const GraspObject plain(m);
  EXPECT_EQ(plain.center(), surface_centroid(m));
  EXPECT_EQ(plain.max_radius(), max_radius(m, surface_centroid(m)));
  EXPECT_EQ(plain.center_of_mass(), plain.center());
  EXPECT_EQ(plain.torque_scale(), plain.max_radius());
  // the same centre given explicitly gives the same R, bit for bit
  const GraspObject same(m, Material::Metal, surface_centroid(m));
  EXPECT_EQ(same.center(), plain.center());
  EXPECT_EQ(same.torque_scale(), plain.torque_scale());
  const Eigen::Vector3d c(5.0, -3.0, 2.0);
  const GraspObject moved(m, Material::Metal, c);
  EXPECT_EQ(moved.center_of_mass(), c);
  EXPECT_EQ(moved.torque_scale(), max_radius(m, c));
  const GraspObject given(m, Material::Rubber, c, 123.0);
  EXPECT_EQ(given.torque_scale(), 123.0);
  EXPECT_EQ(given.material(), Material::Rubber);
  EXPECT_THROW(GraspObject(m, Material::Metal, c, -1.0), std::invalid_argument);
  EXPECT_THROW(GraspObject(m, Material::Metal, Eigen::Vector3d(0, std::nan(""), 0)), std::invalid_argument);
}
