// General (URDF-style) joints, prismatic joints, mm DOFs and mesh parts (hand file version 2):
// kinematics against transforms composed by hand, a DH chain written in general form, the tester's
// parallel jaw (tests/cpp/data/parallel_jaw.json) on boxes and a sphere measured from the link poses,
// mimic coupling, joint limits, the tester's motion bounds checked against sampled motions, and bad
// files refused naming the field.
#include <gtest/gtest.h>

#include "detail/tester_model.hpp"
#include "sqgrasp/dynamics.hpp"
#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/hand.hpp"

#include "hand_file_text.hpp"
#include "sqgrasp/hand_builder.hpp"
#include "sqgrasp/primitives.hpp"
#include "sqgrasp/superquadric.hpp"

#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

using namespace sqgrasp;
using sqgrasp_test::error_of;
using sqgrasp_test::read;
using sqgrasp_test::with;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

std::string data(const std::string& name) { return std::string(SQGRASP_TEST_DATA_DIR) + "/" + name; }

std::shared_ptr<const HandModel> parallel_jaw() {
  static auto hand = std::make_shared<const HandModel>(HandModel::load(data("parallel_jaw.json")));
  return hand;
}

Eigen::Isometry3d pose(const Eigen::Vector3d& t, double angle, const Eigen::Vector3d& axis) {
  Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
  p.translate(t);
  p.rotate(Eigen::AngleAxisd(angle, axis.normalized()));
  return p;
}

LinkDescription box_link(const std::string& name, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  LinkDescription l;
  l.name = name;
  l.parts = {box_mesh(lo, hi)};
  return l;
}

DofDescription dof(const std::string& name, DofUnit unit, double lo, double hi, double v) {
  DofDescription d;
  d.name = name;
  d.type = DofType::Breakaway;
  d.unit = unit;
  d.min = lo;
  d.max = hi;
  d.close_velocity = v;
  return d;
}

JointDescription general(JointType type, const std::string& dof_name, double ratio, const Eigen::Isometry3d& origin,
                         const Eigen::Vector3d& axis, double offset, double lo, double hi, LinkDescription link) {
  JointDescription j;
  j.type = type;
  j.dof = dof_name;
  j.ratio = ratio;
  j.origin = origin;
  j.axis = axis;
  j.offset = offset;
  j.min = lo;
  j.max = hi;
  j.link = std::move(link);
  return j;
}

// A three-joint chain mixing the forms' general kinds: revolute, prismatic, revolute, with tilted
// origins and axes, a rad DOF "bend" (two joints, the second mimicking at -0.5) and a mm DOF "slide".
HandDescription mixed_chain() {
  HandDescription h;
  h.name = "mixed";
  h.dofs = {dof("bend", DofUnit::Rad, -1.0, 1.0, 1.0), dof("slide", DofUnit::Mm, 0.0, 30.0, 2.0)};
  h.palm = box_link("palm", {-20, -20, -10}, {20, 20, 0});
  ChainDescription c;
  c.name = "arm";
  c.base = pose({5, -3, 2}, 0.3, {0, 1, 1});
  c.joints.push_back(general(JointType::Revolute, "bend", 1.0, pose({0, 0, 10}, 0.7, {1, 0, 0}), {1, 2, 3}, 0.2, -1.0,
                             1.0, box_link("l1", {0, -3, -3}, {20, 3, 3})));
  c.joints.push_back(general(JointType::Prismatic, "slide", 1.0, pose({20, 0, 0}, -0.4, {0, 0, 1}), {0, 1, 1}, 5.0, 0.0,
                             30.0, box_link("l2", {-2, -2, -2}, {2, 2, 15})));
  c.joints.push_back(general(JointType::Revolute, "bend", -0.5, pose({0, 1, 15}, 1.1, {1, -1, 0}), {0, 0, -1}, -0.3,
                             -0.5, 0.5, box_link("l3", {0, -2, -2}, {12, 2, 2})));
  h.chains = {c};
  h.self_collision.rule = SelfCollisionRule::None;
  return h;
}
}  // namespace

TEST(GeneralJoints, ForwardKinematicsIsOriginTimesMotionComposedByHand) {
  const HandModel h = HandModel::build(mixed_chain());
  ASSERT_EQ(h.num_joints(), 3);
  EXPECT_EQ(h.joints()[0].type, JointType::Revolute);
  EXPECT_EQ(h.joints()[1].type, JointType::Prismatic);
  EXPECT_EQ(h.dofs()[1].unit, DofUnit::Mm);
  EXPECT_EQ(h.joint_names(), (std::vector<std::string>{"arm_joint1", "arm_joint2", "arm_joint3"}));
  const HandDescription d = mixed_chain();
  const Eigen::Isometry3d palm = pose({100, -50, 30}, 2.0, {3, -1, 2});
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd q(3);
    q << -1.0 + 2.0 * u(rng), 30.0 * u(rng), -0.5 + u(rng);
    std::vector<Eigen::Isometry3d> poses;
    h.link_poses(palm, q, poses);
    Eigen::Isometry3d t = palm * d.chains[0].base;
    for (int k = 0; k < 3; ++k) {
      const JointDescription& jd = d.chains[0].joints[static_cast<size_t>(k)];
      const Eigen::Vector3d n = jd.axis.normalized();
      const double m = q[k] + jd.offset;
      if (jd.type == JointType::Revolute)
        t = t * jd.origin * Eigen::AngleAxisd(m, n);
      else
        t = t * jd.origin * Eigen::Translation3d(m * n);
      EXPECT_LT((poses[static_cast<size_t>(k + 1)].matrix() - t.matrix()).cwiseAbs().maxCoeff(), 1e-12)
          << "trial " << trial << " joint " << k;
    }
  }
}

TEST(GeneralJoints, DhChainInGeneralFormGivesTheSamePosesAndParts) {
  // two_finger_general.json is two_finger.json with each DH joint as a revolute joint about z whose
  // origin is the previous joint's Tx(a): its link frames are the DH ones times Tx(-a).
  const HandModel dh = HandModel::load(data("two_finger.json"));
  const HandModel gen = HandModel::load(data("two_finger_general.json"));
  ASSERT_EQ(dh.num_links(), gen.num_links());
  for (const JointModel& j : gen.joints()) EXPECT_EQ(j.type, JointType::Revolute);
  for (const JointModel& j : dh.joints()) EXPECT_EQ(j.type, JointType::DH);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector2d dofs(trial * 9.0 * kDeg, trial * 12.0 * kDeg);
    const Eigen::Isometry3d palm = pose({10.0 * trial, -3, 7}, 0.4 + trial, {1, 2, 3});
    std::vector<Eigen::Isometry3d> pd, pg;
    dh.link_poses(palm, dh.initial_state(dofs).joints, pd);
    gen.link_poses(palm, gen.initial_state(dofs).joints, pg);
    EXPECT_LT((pd[0].matrix() - pg[0].matrix()).cwiseAbs().maxCoeff(), 1e-9);
    for (int b = 1; b < dh.num_links(); ++b) {
      const JointModel& jm = dh.joints()[static_cast<size_t>(dh.links()[b].joint)];
      const Eigen::Isometry3d shift(Eigen::Translation3d(jm.a, 0, 0));
      EXPECT_LT((pd[b].matrix() - (pg[b] * shift).matrix()).cwiseAbs().maxCoeff(), 1e-9) << dh.links()[b].name;
      // The parts, moved into place, are the same points.
      const TriangleMesh a = transformed(dh.links()[b].mesh, pd[b]), c = transformed(gen.links()[b].mesh, pg[b]);
      ASSERT_EQ(a.vertices.rows(), c.vertices.rows());
      EXPECT_LT((a.vertices - c.vertices).cwiseAbs().maxCoeff(), 1e-9) << dh.links()[b].name;
    }
  }
}

TEST(GeneralJoints, DhChainInGeneralFormGraspsAlike) {
  // The same hand in both forms closes on the same box between its fingers to the same grasp (palm and
  // both proximal links; the motion bounds differ, so the steps may, and the results agree to 1e-3, not
  // to the bit).
  auto dh = std::make_shared<const HandModel>(HandModel::load(data("two_finger.json")));
  auto gen = std::make_shared<const HandModel>(HandModel::load(data("two_finger_general.json")));
  auto object = std::make_shared<GraspObject>(box_mesh({-10, -10, 20}, {10, 10, 50}), Material::Metal);
  const GraspTester td(dh, object), tg(gen, object);
  const Eigen::Isometry3d start = pose({0, 0, -40}, 0.0, {0, 0, 1});
  const GraspResult rd = td.test_pose(start, 0.0), rg = tg.test_pose(start, 0.0);
  EXPECT_EQ(rd.status, GraspStatus::Ok);
  EXPECT_GT(rd.contacts.size(), 1u);
  EXPECT_EQ(rd.status, rg.status);
  EXPECT_EQ(rd.contacts.size(), rg.contacts.size());
  EXPECT_EQ(rd.link_mask, rg.link_mask);
  EXPECT_LT((rd.joints - rg.joints).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_NEAR(rd.quality, rg.quality, 1e-3);
}

namespace {
// The jaws' inner faces are their link frames' x = 0 planes (parallel_jaw.json).
double jaw_gap(const HandModel& h, const GraspResult& r) {
  std::vector<Eigen::Isometry3d> poses;
  h.link_poses(r.palm_pose, r.joints, poses);
  return poses[static_cast<size_t>(h.link_index("right_jaw"))].translation().x() -
         poses[static_cast<size_t>(h.link_index("left_jaw"))].translation().x();
}

int contacts_on(const GraspResult& r, int link) {
  int n = 0;
  for (const Contact& c : r.contacts) n += c.link == link;
  return n;
}

// Palm 60 mm below the object frame's origin, approaching along +z.
GraspResult jaw_grasp(const TriangleMesh& object) {
  const GraspTester t(parallel_jaw(), std::make_shared<GraspObject>(object, Material::Metal));
  return t.test_pose(pose({0, 0, -60}, 0.0, {0, 0, 1}), 0.0);
}
}  // namespace

TEST(ParallelJaw, LoadsWithNamesTypesAndUnits) {
  const HandModel& h = *parallel_jaw();
  EXPECT_EQ(h.joint_names(), (std::vector<std::string>{"left_jaw_joint", "right_jaw_joint"}));
  EXPECT_EQ(h.joint_index("right_jaw_joint"), 1);
  for (const JointModel& j : h.joints()) EXPECT_EQ(j.type, JointType::Prismatic);
  EXPECT_EQ(h.dofs()[0].unit, DofUnit::Mm);
  EXPECT_EQ(h.dofs()[0].min, 0.0);
  EXPECT_EQ(h.dofs()[0].max, 45.0);
  // The axis is stored unit ([2, 0, 0] in the file); the left base is a matrix step, the right origin a translation.
  EXPECT_TRUE(h.joints()[0].axis == Eigen::Vector3d(1, 0, 0));
  EXPECT_TRUE(h.chains()[0].base.translation() == Eigen::Vector3d(-50, 0, 0));
  EXPECT_TRUE(h.joints()[1].origin.translation() == Eigen::Vector3d(50, 0, 0));
  std::vector<Eigen::Isometry3d> poses;
  h.link_poses(Eigen::Isometry3d::Identity(), h.initial_state(Eigen::VectorXd::Constant(1, 12.5)).joints, poses);
  EXPECT_TRUE(poses[1].translation() == Eigen::Vector3d(-37.5, 0, 0));
  EXPECT_TRUE(poses[2].translation() == Eigen::Vector3d(37.5, 0, 0));
}

TEST(ParallelJaw, ClosesOnABoxFaceOnCentredAndOffset) {
  const HandModel& h = *parallel_jaw();
  const int left = h.link_index("left_jaw"), right = h.link_index("right_jaw");
  for (const double shift : {0.0, 10.0, -12.0}) {
    const GraspResult r = jaw_grasp(box_mesh({-20 + shift, -15, -20}, {20 + shift, 15, 20}));
    ASSERT_EQ(r.status, GraspStatus::Ok) << shift;
    EXPECT_GT(contacts_on(r, left), 0) << shift;
    EXPECT_GT(contacts_on(r, right), 0) << shift;
    const double gap = jaw_gap(h, r);
    EXPECT_GE(gap, 40.0) << shift;  // never into the box
    EXPECT_LE(gap, 40.0 + 0.2 + 1e-9) << shift;
    // Each jaw stopped on its own: the left one at its face of the box.
    EXPECT_NEAR(r.joints[0], 30.0 + shift, 0.2) << shift;
    EXPECT_NEAR(r.joints[1], 30.0 - shift, 0.2) << shift;
    for (const Contact& c : r.contacts)
      if (c.link == left || c.link == right) EXPECT_NEAR(std::abs(c.normal.x()), 1.0, 1e-9) << shift;
  }
}

TEST(ParallelJaw, ClosesOnASphereWithTwoAntipodalContacts) {
  TriangleMesh sphere = Superquadric(1.0, 1.0).mesh(25);
  sphere.vertices *= 20.0 / sphere.vertices.rowwise().norm().maxCoeff();  // radius 20 mm
  const GraspResult r = jaw_grasp(sphere);
  ASSERT_EQ(r.status, GraspStatus::Ok);
  const HandModel& h = *parallel_jaw();
  const int left = h.link_index("left_jaw"), right = h.link_index("right_jaw");
  ASSERT_EQ(contacts_on(r, left), 1);
  ASSERT_EQ(contacts_on(r, right), 1);
  Eigen::Vector3d nl, nr;
  for (const Contact& c : r.contacts) {
    if (c.link == left) nl = c.normal;
    if (c.link == right) nr = c.normal;
  }
  EXPECT_GT(-nl.normalized().dot(nr.normalized()), std::cos(1.0 * kDeg));
  EXPECT_NEAR(jaw_gap(h, r), 40.0, 0.2 + 1e-9);
}

TEST(ParallelJaw, ClosingOnNothingEndsAtTheJointLimits) {
  // A plate under the palm stops the approach; the jaws, 12 mm above the palm face, pass over it.
  const GraspResult r = jaw_grasp(box_mesh({-30, -15, -5}, {30, 15, 5}));
  EXPECT_EQ(r.status, GraspStatus::NoFingerContact);
  // At the limit to the DOF tolerance (a DOF within 1e-5 of its max counts as there).
  EXPECT_NEAR(r.joints[0], 45.0, 1e-5);
  EXPECT_NEAR(r.joints[1], 45.0, 1e-5);
  EXPECT_NEAR(r.dofs[0], 45.0, 1e-5);
  const HandModel& h = *parallel_jaw();
  EXPECT_EQ(contacts_on(r, h.link_index("left_jaw")) + contacts_on(r, h.link_index("right_jaw")), 0);
  // The state machine agrees: past the limit the joints stay at max and the DOF cannot close.
  HandState s = h.initial_state(Eigen::VectorXd::Constant(1, 40.0));
  h.advance(s, Eigen::VectorXd::Constant(1, 80.0));
  EXPECT_EQ(s.joints[0], 45.0);
  EXPECT_EQ(s.joints[1], 45.0);
  EXPECT_FALSE(h.dof_can_close(s, 0));
}

TEST(GeneralJoints, MimicJointsMoveTogetherExactly) {
  HandDescription d;
  d.name = "mimic";
  d.dofs = {dof("close", DofUnit::Mm, 0.0, 100.0, 1.0)};
  d.palm = box_link("palm", {-20, -20, -10}, {20, 20, 0});
  for (int c = 0; c < 2; ++c) {
    ChainDescription ch;
    ch.name = c == 0 ? "lead" : "follow";
    const double ratio = c == 0 ? 1.0 : -0.5, offset = c == 0 ? 3.0 : -2.0;
    // The follower closes the other way (ratio < 0), so its range is negative; its -20 limits the DOF to 40.
    ch.joints.push_back(general(JointType::Prismatic, "close", ratio,
                                Eigen::Isometry3d(Eigen::Translation3d(c == 0 ? -40 : 40, 0, 5)), {1, 0, 0}, offset,
                                c == 0 ? 0.0 : -20.0, c == 0 ? 50.0 : 0.0,
                                box_link(ch.name + "_jaw", {-2, -2, 0}, {2, 2, 10})));
    d.chains.push_back(ch);
  }
  const HandModel h = HandModel::build(d);
  EXPECT_EQ(h.dofs()[0].max, 40.0);
  HandState s = h.initial_state(Eigen::VectorXd::Zero(1));
  for (const double v : {0.0, 7.25, 19.5, 33.0, 40.0, 55.0}) {
    h.advance(s, Eigen::VectorXd::Constant(1, v));
    const double dv = std::min(v, 40.0);
    EXPECT_EQ(s.dofs[0], dv);
    EXPECT_EQ(s.joints[0], dv);
    EXPECT_EQ(s.joints[1], -0.5 * dv);
    EXPECT_FALSE(s.breakaway[0] || s.breakaway[1]);
    std::vector<Eigen::Isometry3d> poses;
    h.link_poses(Eigen::Isometry3d::Identity(), s.joints, poses);
    EXPECT_EQ(poses[1].translation().x(), -40.0 + (dv + 3.0));
    EXPECT_EQ(poses[2].translation().x(), 40.0 + (-0.5 * dv - 2.0));
    EXPECT_TRUE(poses[1].linear() == Eigen::Matrix3d::Identity());
  }
}

namespace {
// A chain mixing both forms, with long origins and small links so that the origin terms of the levers
// dominate: DH, general revolute (origin 30 mm out), prismatic (origin 100 mm out, motion 4 to 24 mm),
// DH again.
HandDescription mixed_forms() {
  HandDescription h;
  h.name = "mixed_forms";
  h.dofs = {dof("bend", DofUnit::Rad, -1.0, 1.0, 1.0), dof("slide", DofUnit::Mm, 0.0, 20.0, 3.0)};
  h.palm = box_link("palm", {-20, -20, -10}, {20, 20, 0});
  ChainDescription c;
  c.name = "f";
  JointDescription j0;
  j0.dof = "bend";
  j0.theta_offset = 0.3;
  j0.d = 10;
  j0.a = 50;
  j0.alpha = 0.5;
  j0.min = -1;
  j0.max = 1;
  j0.link = box_link("dh1", {-50, -3, -3}, {0, 3, 3});
  c.joints.push_back(j0);
  c.joints.push_back(general(JointType::Revolute, "bend", 0.7, pose({30, 0, 5}, 0.4, {0, 1, 0}), {0, 1, 0}, 0.1, -0.7,
                             0.7, box_link("rev", {-2, -2, -2}, {2, 2, 2})));
  c.joints.push_back(general(JointType::Prismatic, "slide", 1.0, pose({100, 0, 0}, 0.0, {0, 0, 1}), {1, 1, 0}, 4.0, 0.0,
                             20.0, box_link("pri", {-2, -2, -2}, {2, 2, 2})));
  JointDescription j3 = j0;
  j3.ratio = -0.5;
  j3.theta_offset = 0;
  j3.d = 0;
  j3.a = 20;
  j3.alpha = 0;
  j3.min = -0.5;
  j3.max = 0.5;
  j3.link = box_link("dh2", {-20, -3, -3}, {0, 3, 3});
  c.joints.push_back(j3);
  h.chains = {c};
  h.self_collision.rule = SelfCollisionRule::None;
  return h;
}

// The close stage's conservative advancement is only as safe as the levers: moving joint j alone by dq
// must move every vertex of every link by at most |dq| lever_j (0 when j is not up its chain).
void expect_levers_cover_motions(const HandDescription& d) {
  auto hand = std::make_shared<const HandModel>(HandModel::build(d));
  auto object = std::make_shared<GraspObject>(box_mesh({500, 500, 500}, {510, 510, 510}), Material::Metal);
  const detail::TesterModel m(hand, object, TesterOptions{});
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Isometry3d palm = pose({1, 2, 3}, 0.5, {0, 1, 0});
  const int nj = hand->num_joints();
  double tightest = 0;  // the largest displacement / bound seen: the bounds are not vacuous
  for (int trial = 0; trial < 400; ++trial) {
    Eigen::VectorXd q(nj);
    for (int j = 0; j < nj; ++j)
      q[j] = hand->joints()[j].min + u(rng) * (hand->joints()[j].max - hand->joints()[j].min);
    const int moving = trial % nj;
    const JointModel& jm = hand->joints()[moving];
    Eigen::VectorXd q2 = q;
    q2[moving] = std::min(jm.max, q[moving] + 0.02 * (jm.max - jm.min));
    const double dq = std::abs(q2[moving] - q[moving]);
    std::vector<Eigen::Isometry3d> a, b;
    hand->link_poses(palm, q, a);
    hand->link_poses(palm, q2, b);
    for (int l = 1; l < hand->num_links(); ++l) {
      double lever = 0;
      for (const auto& [j, r] : m.links[l].lever)
        if (j == moving) lever = r;
      const auto& v = m.links[l].vertices;
      for (Eigen::Index i = 0; i < v.rows(); ++i) {
        const Eigen::Vector3d p = v.row(i).transpose();
        const double moved = (b[l] * p - a[l] * p).norm();
        EXPECT_LE(moved, dq * lever + 1e-9) << d.name << " trial " << trial << " link " << l << " joint " << moving;
        if (dq > 0 && lever > 0) tightest = std::max(tightest, moved / (dq * lever));
      }
    }
  }
  EXPECT_GT(tightest, 0.9) << d.name;
}
}  // namespace

TEST(GeneralJoints, TesterMotionBoundsCoverSampledMotions) {
  expect_levers_cover_motions(mixed_chain());
  expect_levers_cover_motions(mixed_forms());
  // A prismatic joint's lever is 1: every point of the links after it moves as far as the joint.
  auto hand = std::make_shared<const HandModel>(HandModel::build(mixed_chain()));
  auto object = std::make_shared<GraspObject>(box_mesh({500, 500, 500}, {510, 510, 510}), Material::Metal);
  const detail::TesterModel m(hand, object, TesterOptions{});
  EXPECT_EQ(m.links[2].lever.front(), std::make_pair(1, 1.0));
  EXPECT_EQ(m.links[3].lever[1], std::make_pair(1, 1.0));
}

TEST(ParallelJaw, DynamicValidationHoldsBelowTwoMuFAndSlipsAbove) {
  // The jaws are sliders with force-limited motors (finger_force F each) on one DOF, so coupled as by
  // the gripper's linkage: a box squeezed between them holds its weight W along the jaw faces (y, z)
  // while W < 2 mu F (Coulomb) and along the closing axis (x) while W < 2 F (the two motors together
  // resist the load through the linkage; beyond, the load opens the jaws). Rubber on metal, mu = 1:
  // both limits are W = 2 F, so 1.25 x holds and 0.8 x slips.
  const GraspTester t(parallel_jaw(),
                      std::make_shared<GraspObject>(box_mesh({-20, -15, -20}, {20, 15, 20}), Material::Metal));
  const GraspResult g = t.test_pose(pose({0, 0, -60}, 0.0, {0, 0, 1}), 0.0);
  ASSERT_EQ(g.status, GraspStatus::Ok);
  const double mu = t.link_friction()[static_cast<size_t>(parallel_jaw()->link_index("left_jaw"))];
  ASSERT_EQ(mu, 1.0);
  DynamicsOptions o;
  const double weight = DynamicValidator(t, o).object_mass() * o.gravity;  // N
  o.finger_force = 1.25 * weight / (2 * mu);
  const DynamicsResult held = DynamicValidator(t, o).validate(g);
  EXPECT_EQ(held.outcome, DynamicOutcome::Held) << outcome_name(held.outcome) << " in phase " << held.phase;
  EXPECT_LT(held.displacement, 2.0);
  o.finger_force = 0.8 * weight / (2 * mu);
  const DynamicsResult slips = DynamicValidator(t, o).validate(g);
  EXPECT_EQ(slips.outcome, DynamicOutcome::Slipped) << outcome_name(slips.outcome);
  // Half the friction (mu 0.5): the face limit W = F falls below the axial one, W = 2 F. At 0.8 x the
  // face limit the jaws hold the axial loads (+x, -x: phases 1, 2) and the box slips along a face.
  o.friction_scale = 0.5;
  o.finger_force = 1.25 * weight / (2 * 0.5 * mu);
  EXPECT_EQ(DynamicValidator(t, o).validate(g).outcome, DynamicOutcome::Held);
  o.finger_force = 0.8 * weight / (2 * 0.5 * mu);
  const DynamicsResult face = DynamicValidator(t, o).validate(g);
  EXPECT_EQ(face.outcome, DynamicOutcome::Slipped) << outcome_name(face.outcome);
  EXPECT_GE(face.phase, 3);
  // The default 20 N holds it in a lift and a shake too.
  for (const DynamicsProtocol p : {DynamicsProtocol::Lift, DynamicsProtocol::Shake}) {
    DynamicsOptions lift;
    lift.protocol = p;
    const DynamicsResult r = DynamicValidator(t, lift).validate(g);
    EXPECT_EQ(r.outcome, DynamicOutcome::Held) << protocol_name(p) << ": " << outcome_name(r.outcome);
  }
}

TEST(GeneralJoints, JointNamesDefaultAndMustBeUnique) {
  const HandModel two = HandModel::load(data("two_finger.json"));
  EXPECT_EQ(two.joint_names(),
            (std::vector<std::string>{"left_joint1", "left_joint2", "right_joint1", "right_joint2"}));
  const HandModel b = HandModel::barrett();
  EXPECT_EQ(b.joint_names().front(), b.chains()[0].name + "_joint1");
  HandDescription d = mixed_chain();
  d.chains[0].joints[2].name = "arm_joint1";  // the default name of joint 0
  try {
    HandModel::build(d);
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("chains[0].joints[2].name: joint name \"arm_joint1\" is used twice"),
              std::string::npos)
        << e.what();
  }
}

TEST(GeneralJoints, BuilderChecksTheGeneralFields) {
  struct Case {
    std::function<void(HandDescription&)> change;
    std::string expect;
  };
  const Case cases[] = {
      {[](HandDescription& d) { d.chains[0].joints[1].axis.setZero(); },
       "chains[0].joints[1].axis: expected a non-zero axis"},
      {[](HandDescription& d) { d.chains[0].joints[0].axis[2] = NAN; }, "chains[0].joints[0].axis[2]"},
      {[](HandDescription& d) { d.chains[0].joints[2].origin.linear()(0, 1) = 0.1; },
       "chains[0].joints[2].origin: expected a rigid transform"},
      {[](HandDescription& d) { d.chains[0].joints[0].offset = INFINITY; }, "chains[0].joints[0].offset"},
      {[](HandDescription& d) { d.chains[0].joints[1].min = 40; }, "chains[0].joints[1]: min = 40 > max = 30 mm"},
      {[](HandDescription& d) { d.dofs[1].min = 50; }, "dofs[1]: min = 50 > max = 30 mm"},
      {[](HandDescription& d) { d.chains[0].joints[0].type = static_cast<JointType>(7); },
       "chains[0].joints[0].type: unknown joint type"},
  };
  for (const Case& c : cases) {
    HandDescription d = mixed_chain();
    c.change(d);
    std::string e = "(no error)";
    try {
      HandModel::build(d);
    } catch (const std::invalid_argument& ex) {
      e = ex.what();
    }
    EXPECT_NE(e.find(c.expect), std::string::npos) << "want \"" << c.expect << "\"\n got \"" << e << "\"";
  }
}

TEST(HandFileV2, BadFilesNameTheField) {
  const std::string ok = read(data("parallel_jaw.json"));
  ASSERT_NO_THROW(HandModel::from_json_text(ok));
  const std::string two = read(data("two_finger.json"));
  const std::string v1 = with(ok, "\"version\": 2", "\"version\": 1");
  struct Case {
    std::string text, expect;
  };
  const std::string left_joint = "\"name\": \"left_jaw_joint\", \"type\": \"prismatic\"";
  const Case cases[] = {
      {with(ok, left_joint, "\"name\": \"left_jaw_joint\", \"type\": \"helical\""),
       "chains[0].joints[0].type: joint type \"helical\" is unknown: allowed \"revolute\", \"prismatic\""},
      {with(ok, "\"axis\": [2, 0, 0]", "\"axis\": [0, 0, 0]"), "chains[0].joints[0].axis: expected a non-zero axis"},
      {with(ok, "[[1, 0, 0, -50], [0, 1, 0, 0], [0, 0, 1, 0]]", "[[1, 0, 0, -50], [0, 1, 0.1, 0], [0, 0, 1, 0]]"),
       "chains[0].base[0].matrix: expected a rigid transform"},
      {with(ok, "[[1, 0, 0, -50], [0, 1, 0, 0], [0, 0, 1, 0]]", "[[-1, 0, 0, -50], [0, 1, 0, 0], [0, 0, 1, 0]]"),
       "chains[0].base[0].matrix: expected a rigid transform"},
      {with(ok, "[[1, 0, 0, -50], [0, 1, 0, 0], [0, 0, 1, 0]]", "[[1, 0, 0, -50], [0, 1, 0, 0]]"),
       "chains[0].base[0].matrix: expected 3 rows of 4 numbers"},
      {with(ok, "\"ratio\": 1,\n        \"min\": 0, \"max\": 45,",
            "\"ratio\": 1,\n        \"min_deg\": 0, \"max\": 45,"),
       "chains[0].joints[0].min_deg: a prismatic joint's limits and offset are in mm"},
      {with(ok, "\"unit\": \"mm\", \"min\": 0, \"max\": 45", "\"unit\": \"mm\", \"min_deg\": 0, \"max\": 45"),
       "dofs[0].min_deg: a DOF with \"unit\": \"mm\" has its limits in \"min\" and \"max\" (mm)"},
      {with(ok, "\"unit\": \"mm\"", "\"unit\": \"inch\""), "dofs[0].unit: DOF unit \"inch\" is unknown"},
      {with(ok, "\"name\": \"right_jaw_joint\"", "\"name\": \"left_jaw_joint\""),
       "chains[1].joints[0].name: joint name \"left_jaw_joint\" is used twice"},
      {with(ok, "[0, -10, 12], [8, -10, 12], [8, 10, 12]", "[0, -10, 12], [8, -10, 12], [4, 5, 20]"),
       "chains[1].joints[0].link.parts[0] (link \"right_jaw\", part 0): not convex"},
      {with(ok, "[0, 2, 1], [0, 3, 2]", "[0, 2, 1], [0, 3, 9]"),
       "chains[1].joints[0].link.parts[0].faces[1][2]: vertex index 9 is out of range"},
      {with(ok, "\"type\": \"prismatic\", \"origin\"", "\"type\": \"revolute\", \"origin\""),
       "chains[1].joints[0].min: a revolute joint's limits and offset are in degrees"},
      // The new fields under version 1 (or no version) are refused by name.
      {v1, "dofs[0].unit: this field needs \"version\": 2 at the top of the file (this file is version 1)"},
      {with(v1, "\"unit\": \"mm\", \"min\": 0, \"max\": 45", "\"min_deg\": 0, \"max_deg\": 45"),
       "chains[0].base[0].matrix: this field needs \"version\": 2"},
      {with(with(v1, "\"unit\": \"mm\", \"min\": 0, \"max\": 45", "\"min_deg\": 0, \"max_deg\": 45"),
            "[{\"matrix\": [[1, 0, 0, -50], [0, 1, 0, 0], [0, 0, 1, 0]]}]", "[{\"translate\": [-50, 0, 0]}]"),
       "chains[0].joints[0].type: this field needs \"version\": 2"},
      {with(two, "{\"dof\": \"tip\", \"ratio\": 0.5", "{\"name\": \"rt\", \"dof\": \"tip\", \"ratio\": 0.5"),
       "chains[1].joints[1].name: this field needs \"version\": 2"},
      {with(two, "\"dof\": \"grip\", \"ratio\": -1,", "\"type\": \"revolute\", \"dof\": \"grip\", \"ratio\": -1,"),
       "chains[0].joints[0].type: this field needs \"version\": 2"},
      {with(two, "\"parts\": [{\"type\": \"cylinder\"",
            "\"parts\": [{\"type\": \"mesh\", \"vertices\": [], \"faces\": []}, {\"type\": \"cylinder\""),
       "palm.parts[0].type: this field needs \"version\": 2"},
      {with(ok, "\"version\": 2", "\"version\": 3"), "version: version 3 is not supported: allowed 1, 2"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "want \"" << c.expect << "\"\n got \"" << e << "\"";
    EXPECT_NE(e.find("(in test.json)"), std::string::npos) << e;
  }
}

// A surface grasp means the same for any hand: the hand's approach direction goes along -n and its
// approach point to p + standoff * n, wherever its palm frame is; the Barrett's pose is untouched.
TEST(ApproachFrame, SurfacePosePutsTheApproachPointAndDirection) {
  const std::string text =
      with(read(data("two_finger_general.json")), R"("approach": {"point": [0, 0, 5], "direction": [0, 0, 2]})",
           R"("approach": {"point": [11, -3, 20], "direction": [1, 0, 0]})");
  const HandModel hand = HandModel::from_json_text(text, "approach.json");
  const Eigen::Vector3d p(10, 20, 30), n = Eigen::Vector3d(1, 2, 2).normalized();
  for (double roll : {0.0, 1.0, -2.5}) {
    const Eigen::Isometry3d palm = palm_pose_on_surface(hand, p, n, roll, 7.0);
    EXPECT_LT((palm * hand.approach_point() - (p + 7.0 * n)).norm(), 1e-12);
    EXPECT_LT((palm.linear() * hand.approach_direction() + n).norm(), 1e-12);
    // roll turns the hand about the approach as it turns the Barrett's palm
    const Eigen::Isometry3d barrett = palm_pose_on_surface(p, n, roll, 7.0);
    EXPECT_TRUE((palm * approach_frame(hand)).matrix().isApprox(barrett.matrix(), 1e-12)) << roll;
  }
  const auto b = HandModel::barrett();
  const Eigen::Isometry3d same = palm_pose_on_surface(b, p, n, 0.4, 50.0), base = palm_pose_on_surface(p, n, 0.4, 50.0);
  EXPECT_EQ(0, std::memcmp(same.data(), base.data(), sizeof(double) * 16));
}
