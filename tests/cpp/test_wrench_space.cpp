// Contact wrenches: GraspIt!'s tangent frame, the friction pyramid's edges and torques, bad input.
#include <gtest/gtest.h>

#include "sqgrasp/wrench_space.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <stdexcept>
#include <string>

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;

Contact contact(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double mu) {
  Contact c;
  c.position = p;
  c.normal = n;
  c.mu = mu;
  return c;
}
}  // namespace

TEST(WrenchSpace, TangentFrameIsGraspItsAndOrthonormal) {
  Eigen::Vector3d t1, t2;
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  tangent_frame(n, t1, t2);
  EXPECT_NEAR(t1.norm(), 1.0, 1e-15);
  EXPECT_NEAR(t2.norm(), 1.0, 1e-15);
  EXPECT_NEAR(t1.dot(n), 0.0, 1e-15);
  EXPECT_NEAR(t2.dot(n), 0.0, 1e-15);
  EXPECT_TRUE((t1 - n.cross(Eigen::Vector3d::UnitX()).normalized()).norm() < 1e-15);
  EXPECT_TRUE((t2 - n.cross(t1)).norm() < 1e-15);
  // Along X, n x X vanishes: GraspIt! uses n x Z.
  tangent_frame(-Eigen::Vector3d::UnitX(), t1, t2);
  EXPECT_TRUE((t1 - Eigen::Vector3d(0, 1, 0)).norm() < 1e-15);  // (-X) x Z = +Y
  EXPECT_TRUE((t2 - Eigen::Vector3d(-1, 0, 0).cross(t1)).norm() < 1e-15);
}

TEST(WrenchSpace, PyramidEdgesAndTorques) {
  const Eigen::Vector3d p(10, 20, 30), c(1, 2, 3), n = Eigen::Vector3d(0, 0, -1);
  const Wrenches w = contact_wrenches({contact(p, 2.5 * n, 0.5)}, c, 4.0, 8);  // non-unit normal: normalised
  ASSERT_EQ(w.rows(), 8);
  Eigen::Vector3d t1, t2;
  tangent_frame(n, t1, t2);
  for (int j = 0; j < 8; ++j) {
    const Eigen::Vector3d f = n + 0.5 * (std::cos(2 * kPi * j / 8) * t1 + std::sin(2 * kPi * j / 8) * t2);
    EXPECT_TRUE((w.row(j).head<3>().transpose() - f).norm() < 1e-15) << j;
    EXPECT_TRUE((w.row(j).tail<3>().transpose() - (p - c).cross(f) / 4.0).norm() < 1e-14) << j;
    EXPECT_NEAR(f.dot(n), 1.0, 1e-15);  // unit normal height
  }
  // Frictionless: one wrench, the normal alone.
  const Wrenches w0 = contact_wrenches({contact(p, n, 0.0), contact(p, n, 0.2)}, c, 4.0, 5);
  EXPECT_EQ(w0.rows(), 6);
  EXPECT_EQ(num_contact_wrenches({contact(p, n, 0.0), contact(p, n, 0.2)}, 5), 6);
  EXPECT_TRUE((w0.row(0).head<3>().transpose() - n).norm() < 1e-15);
  EXPECT_EQ(contact_wrenches({}, c, 1.0).rows(), 0);
}

TEST(WrenchSpace, BadInputNamesTheArgument) {
  const Eigen::Vector3d z = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::UnitZ();
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([&] { contact_wrenches({contact(z, n, 0.5)}, z, 1.0, 2); }).find("cone_edges = 2"),
            std::string::npos);
  EXPECT_NE(message([&] { contact_wrenches({contact(z, n, 0.5)}, z, 0.0); }).find("torque_scale = 0"),
            std::string::npos);
  EXPECT_NE(message([&] { contact_wrenches({contact(z, n, 0.5)}, z, NAN); }).find("torque_scale"), std::string::npos);
  EXPECT_NE(message([&] { contact_wrenches({contact(z, z, 0.5)}, z, 1.0); }).find("contacts[0].normal"),
            std::string::npos);
  EXPECT_NE(message([&] {
              contact_wrenches({contact(z, n, 0.5), contact(z, n, -0.1)}, z, 1.0);
            }).find("contacts[1].mu = -0.1"),
            std::string::npos);
  EXPECT_NE(message([&] {
              contact_wrenches({contact(Eigen::Vector3d(INFINITY, 0, 0), n, 0.5)}, z, 1.0);
            }).find("contacts[0].position"),
            std::string::npos);
  EXPECT_NE(message([&] { contact_wrenches({contact(z, n, 0.5)}, Eigen::Vector3d(0, NAN, 0), 1.0); }).find("center"),
            std::string::npos);
}
