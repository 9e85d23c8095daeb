// expect_same_hand: two HandModels compared field for field and pose for pose, exactly (shared by
// test_hand_lookup.cpp and test_hand_builder.cpp). source() is not compared: it says where each came from.
#pragma once

#include <gtest/gtest.h>

#include "sqgrasp/hand.hpp"

#include <string>
#include <vector>

namespace sqgrasp_test {

inline void expect_same_mesh(const sqgrasp::TriangleMesh& a, const sqgrasp::TriangleMesh& b, const std::string& what) {
  ASSERT_EQ(a.vertices.rows(), b.vertices.rows()) << what;
  ASSERT_EQ(a.faces.rows(), b.faces.rows()) << what;
  EXPECT_TRUE(a.vertices == b.vertices) << what;  // exact
  EXPECT_TRUE(a.faces == b.faces) << what;
}

// The same joint values (and palm poses) give the same link poses, bit for bit; update_link_poses too.
inline void expect_same_poses(const sqgrasp::HandModel& a, const sqgrasp::HandModel& b) {
  ASSERT_EQ(a.num_joints(), b.num_joints());
  Eigen::Isometry3d palm = Eigen::Isometry3d::Identity();
  for (int trial = 0; trial < 4; ++trial) {
    Eigen::VectorXd q(a.num_joints());
    for (int j = 0; j < q.size(); ++j) q[j] = 0.1 * (j + 1) * (trial + 1) - 0.35 * trial;
    std::vector<Eigen::Isometry3d> pa, pb;
    a.link_poses(palm, q, pa);
    b.link_poses(palm, q, pb);
    ASSERT_EQ(pa.size(), pb.size());
    for (size_t k = 0; k < pa.size(); ++k)
      EXPECT_TRUE(pa[k].matrix() == pb[k].matrix()) << "trial " << trial << " link " << k;
    // Through the DOFs too: initial_state's clamping and coupling.
    Eigen::VectorXd dofs(a.num_dofs());
    for (int d = 0; d < dofs.size(); ++d) dofs[d] = 0.3 * (d + 1) + 0.2 * trial;
    const sqgrasp::HandState sa = a.initial_state(dofs), sb = b.initial_state(dofs);
    EXPECT_TRUE(sa.dofs == sb.dofs) << trial;
    EXPECT_TRUE(sa.joints == sb.joints) << trial;
    palm = palm * Eigen::Translation3d(10.0 * trial, -3.0, 7.5) *
           Eigen::AngleAxisd(0.4 + trial, Eigen::Vector3d(1, 2, 3).normalized());
  }
}

// Every field of the model, compared exactly.
inline void expect_same_hand(const sqgrasp::HandModel& a, const sqgrasp::HandModel& b) {
  using namespace sqgrasp;
  EXPECT_EQ(a.name(), b.name());
  EXPECT_TRUE(a.approach_direction() == b.approach_direction());
  EXPECT_TRUE(a.approach_point() == b.approach_point());
  ASSERT_EQ(a.num_dofs(), b.num_dofs());
  for (int i = 0; i < a.num_dofs(); ++i) {
    const DofModel &x = a.dofs()[i], &y = b.dofs()[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.type, y.type) << x.name;
    EXPECT_EQ(x.unit, y.unit) << x.name;
    EXPECT_EQ(x.min, y.min) << x.name;
    EXPECT_EQ(x.max, y.max) << x.name;
    EXPECT_EQ(x.close_velocity, y.close_velocity) << x.name;
    EXPECT_EQ(a.dof_joints(i), b.dof_joints(i)) << x.name;
  }
  ASSERT_EQ(a.num_joints(), b.num_joints());
  for (int j = 0; j < a.num_joints(); ++j) {
    const JointModel &x = a.joints()[j], &y = b.joints()[j];
    EXPECT_EQ(x.name, y.name) << j;
    EXPECT_EQ(a.joint_index(x.name), j);
    EXPECT_EQ(x.type, y.type) << j;
    EXPECT_TRUE(x.origin.matrix() == y.origin.matrix()) << j;
    EXPECT_TRUE(x.axis == y.axis) << j;
    EXPECT_EQ(x.offset, y.offset) << j;
    EXPECT_EQ(x.dof, y.dof) << j;
    EXPECT_EQ(x.ratio, y.ratio) << j;
    EXPECT_EQ(x.theta_offset, y.theta_offset) << j;
    EXPECT_EQ(x.d, y.d) << j;
    EXPECT_EQ(x.a, y.a) << j;
    EXPECT_EQ(x.alpha, y.alpha) << j;
    EXPECT_EQ(x.min, y.min) << j;
    EXPECT_EQ(x.max, y.max) << j;
    EXPECT_EQ(x.chain, y.chain) << j;
  }
  ASSERT_EQ(a.num_links(), b.num_links());
  for (int k = 0; k < a.num_links(); ++k) {
    const LinkModel &x = a.links()[k], &y = b.links()[k];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(a.link_index(x.name), k);
    EXPECT_EQ(x.chain, y.chain) << x.name;
    EXPECT_EQ(x.joint, y.joint) << x.name;
    EXPECT_EQ(x.material, y.material) << x.name;
    ASSERT_EQ(x.parts.size(), y.parts.size()) << x.name;
    for (size_t p = 0; p < x.parts.size(); ++p)
      expect_same_mesh(x.parts[p], y.parts[p], x.name + " part " + std::to_string(p));
    expect_same_mesh(x.mesh, y.mesh, x.name);
    for (int m = 0; m < kNumMaterials; ++m)
      EXPECT_EQ(a.friction(k, static_cast<Material>(m)), b.friction(k, static_cast<Material>(m))) << x.name;
    for (int l = 0; l < a.num_links(); ++l) EXPECT_EQ(a.collides(k, l), b.collides(k, l)) << x.name << " vs " << l;
  }
  ASSERT_EQ(a.chains().size(), b.chains().size());
  for (size_t c = 0; c < a.chains().size(); ++c) {
    EXPECT_EQ(a.chains()[c].name, b.chains()[c].name);
    EXPECT_TRUE(a.chains()[c].base.matrix() == b.chains()[c].base.matrix()) << a.chains()[c].name;
    EXPECT_EQ(a.chains()[c].joints, b.chains()[c].joints);
    EXPECT_EQ(a.chains()[c].links, b.chains()[c].links);
  }
  EXPECT_EQ(a.self_collision_pairs(), b.self_collision_pairs());
  expect_same_poses(a, b);
}

}  // namespace sqgrasp_test
