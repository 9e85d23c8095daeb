// hand_frame_features on a grasp worked by hand: the palm frame of design.md, a point's cell, the moments,
// the standoff; and the sizes it refuses. (tests/python/test_geometry_prior.py compares it with an
// independent numpy reading of the layout on a real mesh.)
#include <gtest/gtest.h>

#include "sqgrasp/hand_frame_features.hpp"

#include <cmath>
#include <stdexcept>

using namespace sqgrasp;

TEST(HandFrameFeatures, AGraspWorkedByHand) {
  // grasp at (100, 0, 0), normal +X, roll 0: palm z = -X, y = object +Z, x = y x z = -Y
  Eigen::Matrix3Xd cloud(3, 2);
  cloud.col(0) << 60, 20, 30;   // d = (-40, 20, 30): x = -20, y = 30, z = 40 -> cell (1, 5, 2)
  cloud.col(1) << 100, 0, 300;  // y = 300: outside the grid and the palm's footprint
  Eigen::Matrix3Xd p(3, 1), n(3, 1);
  p.col(0) << 100, 0, 0;
  n.col(0) << 1, 0, 0;
  Eigen::VectorXd roll(1), spread(1);
  roll << 0.0;
  spread << 0.3;
  const HandFrameGrid grid;
  const auto f = hand_frame_features(cloud, Eigen::Vector3d::Zero(), 123.0, p, n, roll, spread, grid);
  ASSERT_EQ(f.rows(), 1);
  ASSERT_EQ(f.cols(), grid.features());
  const int cell = (1 * grid.ny + 5) * grid.nz + 2;
  for (int c = 0; c < grid.cells(); ++c) EXPECT_EQ(f(0, c), c == cell ? 0.5 : 0.0) << "cell " << c;
  const double* e = f.data() + grid.cells();
  EXPECT_NEAR(e[0], 0.0, 1e-12);  // the centre (0, 0, 0): 100 mm straight ahead
  EXPECT_NEAR(e[1], 0.0, 1e-12);
  EXPECT_NEAR(e[2], 100.0, 1e-12);
  EXPECT_NEAR(e[3], 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(e[4], std::cos(0.3));
  EXPECT_DOUBLE_EQ(e[5], std::sin(0.3));
  EXPECT_EQ(e[6], 123.0);
  EXPECT_NEAR(e[7], -20.0, 1e-6);  // the one point inside: its mean, no spread
  EXPECT_NEAR(e[8], 30.0, 1e-6);
  EXPECT_NEAR(e[9], 40.0, 1e-6);
  // the moments divide by count + 1e-9 (an empty grid gives zeros, not NaN): one point's spread reads
  // sqrt(2e-9) x its offset, 1.3e-3 mm here, not 0
  EXPECT_NEAR(e[10], 0.0, 1e-2);
  EXPECT_NEAR(e[11], 0.0, 1e-2);
  EXPECT_NEAR(e[12], 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(e[13], 0.5);
  EXPECT_NEAR(e[14], 40.0, 1e-12);  // the standoff: the first point within the palm's footprint
  // a quarter turn of roll (right-handed about the approach -X) turns the palm's y to object +Y, x to +Z
  roll << M_PI / 2;
  const auto g = hand_frame_features(cloud, Eigen::Vector3d::Zero(), 123.0, p, n, roll, spread, grid);
  EXPECT_NEAR(g(0, grid.cells() + 7), 30.0, 1e-6);
  EXPECT_NEAR(g(0, grid.cells() + 8), 20.0, 1e-6);
}

TEST(HandFrameFeatures, RefusesSizesThatDisagree) {
  Eigen::Matrix3Xd cloud = Eigen::Matrix3Xd::Zero(3, 4), p = Eigen::Matrix3Xd::Zero(3, 2), n(3, 2);
  n << 0, 0, 0, 0, 1, 1;
  const Eigen::VectorXd two = Eigen::VectorXd::Zero(2), one = Eigen::VectorXd::Zero(1);
  EXPECT_THROW(hand_frame_features(cloud, Eigen::Vector3d::Zero(), 1.0, p, n, one, two), std::invalid_argument);
  EXPECT_THROW(hand_frame_features(Eigen::Matrix3Xd(3, 0), Eigen::Vector3d::Zero(), 1.0, p, n, two, two),
               std::invalid_argument);
  HandFrameGrid flat;
  flat.z_hi = flat.z_lo;
  EXPECT_THROW(hand_frame_features(cloud, Eigen::Vector3d::Zero(), 1.0, p, n, two, two, flat), std::invalid_argument);
}
