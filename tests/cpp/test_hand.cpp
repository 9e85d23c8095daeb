// The hand model against independent references: the forward-kinematics table of
// graspit-facts.md §1.4 and the spread positions derived by hand from §1.3, the breakaway rules of
// §3.5, the bounding boxes of §1.7 and grasping faces of §1.5, FCL for self-collision, a second
// hand file for generality, and the named errors of bad files.
#include <gtest/gtest.h>

#include "sqgrasp/hand.hpp"

#include "hand_file_text.hpp"
#include "sqgrasp/primitives.hpp"

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>

using namespace sqgrasp;
using sqgrasp_test::error_of;
using sqgrasp_test::with;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

const HandModel& barrett() {
  static const HandModel h = HandModel::barrett();
  return h;
}

std::string read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// DOF values in degrees, in the Barrett order (spread, finger1, finger2, thumb).
Eigen::VectorXd deg(double s, double f1, double f2, double f3) { return Eigen::Vector4d(s, f1, f2, f3) * kDeg; }

std::vector<Eigen::Isometry3d> poses_for(const HandModel& h, const Eigen::VectorXd& dofs,
                                         const Eigen::Isometry3d& palm = Eigen::Isometry3d::Identity()) {
  std::vector<Eigen::Isometry3d> p;
  h.link_poses(palm, h.initial_state(dofs).joints, p);
  return p;
}

Eigen::Vector3d origin(const HandModel& h, const std::vector<Eigen::Isometry3d>& p, const char* link) {
  const int b = h.link_index(link);
  EXPECT_GE(b, 0) << link;
  return p[b].translation();
}

#define EXPECT_VEC_NEAR(a, b, tol) \
  EXPECT_LT(((a) - (b)).norm(), tol) << "got " << (a).transpose() << ", want " << (b).transpose()

}  // namespace

// ---------------------------------------------------------------------------------------------
// The model as loaded.

TEST(Barrett, DofsJointsLinksAndLimits) {
  const HandModel& h = barrett();
  EXPECT_EQ(h.name(), "barrett");
  ASSERT_EQ(h.num_dofs(), 4);
  ASSERT_EQ(h.num_joints(), 8);
  ASSERT_EQ(h.num_links(), 9);
  const char* links[] = {"palm",           "finger1_knuckle", "finger1_proximal",
                         "finger1_distal", "finger2_knuckle", "finger2_proximal",
                         "finger2_distal", "thumb_proximal",  "thumb_distal"};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(h.links()[i].name, links[i]);
  EXPECT_EQ(h.dofs()[0].type, DofType::Rigid);
  for (int d = 1; d < 4; ++d) EXPECT_EQ(h.dofs()[d].type, DofType::Breakaway);
  EXPECT_NEAR(h.dofs()[0].min, 0.0, 1e-15);
  EXPECT_NEAR(h.dofs()[0].max, kPi, 1e-12);
  for (int d = 1; d < 4; ++d) {
    // The distal joint alone would allow 144 / (1/3) = 432 deg: the tightest limit is the proximal's.
    EXPECT_NEAR(h.dofs()[d].min, 0.0, 1e-15);
    EXPECT_NEAR(h.dofs()[d].max, 144.0 * kDeg, 1e-12);
  }
  EXPECT_EQ(h.dofs()[0].close_velocity, 0.0);
  for (int d = 1; d < 4; ++d) EXPECT_EQ(h.dofs()[d].close_velocity, 1.0);
  EXPECT_VEC_NEAR(h.approach_direction(), Eigen::Vector3d(0, 0, 1), 1e-15);
  EXPECT_VEC_NEAR(h.approach_point(), Eigen::Vector3d(0, 0, 0), 1e-15);
  // Joint coupling: each finger DOF drives its proximal joint at 1 and its distal at 1/3.
  for (const char* f : {"finger1", "finger2", "thumb"}) {
    const std::vector<int>& js = h.dof_joints(h.dof_index(f));
    ASSERT_EQ(js.size(), 2u) << f;
    EXPECT_EQ(h.joints()[js[0]].ratio, 1.0);
    EXPECT_NEAR(h.joints()[js[1]].ratio, 1.0 / 3.0, 1e-9);
    EXPECT_NEAR(h.joints()[js[0]].theta_offset, 5 * kDeg, 1e-15);
    EXPECT_NEAR(h.joints()[js[1]].theta_offset, 40 * kDeg, 1e-15);
  }
  EXPECT_EQ(h.dof_joints(0).size(), 2u);  // the spread drives both knuckles
}

TEST(Barrett, MaterialsPerLink) {
  const HandModel& h = barrett();
  for (const LinkModel& b : h.links()) {
    const bool distal = b.name.find("distal") != std::string::npos;
    EXPECT_EQ(b.material, distal ? Material::Rubber : Material::Plastic) << b.name;
  }
  // Against every object material, each link gets the table's mu for its own material.
  for (int m = 0; m < kNumMaterials; ++m) {
    const Material obj = static_cast<Material>(m);
    EXPECT_EQ(h.friction(h.link_index("palm"), obj), static_friction(Material::Plastic, obj));
    EXPECT_EQ(h.friction(h.link_index("thumb_distal"), obj), static_friction(Material::Rubber, obj));
  }
  EXPECT_DOUBLE_EQ(h.friction(h.link_index("finger1_proximal"), Material::Metal), 0.2);
  EXPECT_DOUBLE_EQ(h.friction(h.link_index("finger2_distal"), Material::Metal), 1.0);
  EXPECT_THROW(h.friction(9, Material::Metal), std::invalid_argument);
}

TEST(Barrett, SelfCollisionRules) {
  const HandModel& h = barrett();
  auto on = [&](const char* a, const char* b) { return h.collides(h.link_index(a), h.link_index(b)); };
  // §1.8: palm vs link 0 of every chain off.
  EXPECT_FALSE(on("palm", "finger1_knuckle"));
  EXPECT_FALSE(on("palm", "finger2_knuckle"));
  EXPECT_FALSE(on("palm", "thumb_proximal"));
  // Palm vs the other links on.
  for (const char* b : {"finger1_proximal", "finger1_distal", "finger2_proximal", "finger2_distal", "thumb_distal"})
    EXPECT_TRUE(on("palm", b)) << b;
  // One chain: off.
  EXPECT_FALSE(on("finger1_knuckle", "finger1_proximal"));
  EXPECT_FALSE(on("finger1_knuckle", "finger1_distal"));
  EXPECT_FALSE(on("finger2_proximal", "finger2_distal"));
  EXPECT_FALSE(on("thumb_proximal", "thumb_distal"));
  // Different fingers: on.
  EXPECT_TRUE(on("finger1_knuckle", "finger2_knuckle"));
  EXPECT_TRUE(on("finger1_distal", "finger2_distal"));
  EXPECT_TRUE(on("finger2_knuckle", "thumb_proximal"));
  EXPECT_TRUE(on("finger1_proximal", "thumb_distal"));
  // The pair list is exactly the enabled pairs, each once with i < j, and collides() is symmetric.
  int enabled = 0;
  for (int a = 0; a < h.num_links(); ++a) {
    EXPECT_FALSE(h.collides(a, a));
    for (int b = a + 1; b < h.num_links(); ++b) {
      EXPECT_EQ(h.collides(a, b), h.collides(b, a));
      enabled += h.collides(a, b);
    }
  }
  EXPECT_EQ(static_cast<int>(h.self_collision_pairs().size()), enabled);
  for (const auto& [a, b] : h.self_collision_pairs()) {
    EXPECT_LT(a, b);
    EXPECT_TRUE(h.collides(a, b));
  }
  // 5 palm pairs + finger1 x finger2 (9) + fingers 1, 2 x thumb (2 * 3 * 2 = 12).
  EXPECT_EQ(enabled, 5 + 9 + 12);
}

// ---------------------------------------------------------------------------------------------
// Forward kinematics.

TEST(Kinematics, DhTransformIsTheElementaryProduct) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int i = 0; i < 20; ++i) {
    const double th = u(rng), d = 10 * u(rng), a = 10 * u(rng), al = u(rng);
    Eigen::Isometry3d ref = Eigen::Isometry3d::Identity();
    ref.rotate(Eigen::AngleAxisd(th, Eigen::Vector3d::UnitZ()));
    ref.translate(Eigen::Vector3d(0, 0, d));
    ref.translate(Eigen::Vector3d(a, 0, 0));
    ref.rotate(Eigen::AngleAxisd(al, Eigen::Vector3d::UnitX()));
    EXPECT_LT((dh_transform(th, d, a, al).matrix() - ref.matrix()).norm(), 1e-12);
  }
}

TEST(Kinematics, ThumbMatchesFactsTable) {
  // graspit-facts.md §1.4: distal joint (= origin of the proximal link's frame) and the distal-link
  // frame origin, palm frame, for the thumb DOF f (any spread).
  struct Row {
    double f;
    Eigen::Vector3d joint, tip;
  };
  const Row rows[] = {{0, {0, -119.7, 5.1}, {0, -158.6, 44.0}},  {30, {0, -107.3, 39.2}, {0, -112.1, 93.9}},
                      {60, {0, -79.6, 62.4}, {0, -48.0, 107.5}}, {90, {0, -43.9, 68.7}, {0, 9.2, 83.0}},
                      {120, {0, -9.8, 56.3}, {0, 40.0, 33.1}},   {144, {0, 10.0, 35.1}, {0, 40.0, -11.1}}};
  const HandModel& h = barrett();
  for (const Row& r : rows) {
    for (double spread : {0.0, 75.0}) {
      const auto p = poses_for(h, deg(spread, 0, 0, r.f));
      EXPECT_VEC_NEAR(origin(h, p, "thumb_proximal"), r.joint, 0.1) << "f = " << r.f;
      EXPECT_VEC_NEAR(origin(h, p, "thumb_distal"), r.tip, 0.1) << "f = " << r.f;
    }
    // At spread 0, finger 1 is the thumb with y negated at x = +25, finger 2 at x = -25.
    const auto p = poses_for(h, deg(0, r.f, r.f, 0));
    const Eigen::Vector3d m1(25, -r.joint.y(), r.joint.z()), t1(25, -r.tip.y(), r.tip.z());
    EXPECT_VEC_NEAR(origin(h, p, "finger1_proximal"), m1, 0.1) << "f = " << r.f;
    EXPECT_VEC_NEAR(origin(h, p, "finger1_distal"), t1, 0.1) << "f = " << r.f;
    EXPECT_VEC_NEAR(origin(h, p, "finger2_proximal"), Eigen::Vector3d(-25, m1.y(), m1.z()), 0.1);
    EXPECT_VEC_NEAR(origin(h, p, "finger2_distal"), Eigen::Vector3d(-25, t1.y(), t1.z()), 0.1);
  }
}

TEST(Kinematics, SpreadMovesTheProximalJointsMirrorWise) {
  const HandModel& h = barrett();
  // Derived by hand from §1.3: the proximal joint (= knuckle frame origin) circles the spread axis
  // at (+-25, 0) with radius 50, finger 1 toward +x, finger 2 toward -x.
  const double s3 = 50 * std::sqrt(3.0) / 2;  // 50 sin 60
  struct Row {
    double s;
    Eigen::Vector3d f1, f2;
  };
  const Row rows[] = {
      {0, {25, 50, -1}, {-25, 50, -1}}, {60, {25 + s3, 25, -1}, {-25 - s3, 25, -1}}, {90, {75, 0, -1}, {-75, 0, -1}}};
  for (const Row& r : rows) {
    const auto p = poses_for(h, deg(r.s, 0, 0, 0));
    EXPECT_VEC_NEAR(origin(h, p, "finger1_knuckle"), r.f1, 0.1) << "s = " << r.s;
    EXPECT_VEC_NEAR(origin(h, p, "finger2_knuckle"), r.f2, 0.1) << "s = " << r.s;
  }
  // At s = 0 the fingers' grasping faces (link +y) oppose the thumb's when the proximal links
  // stand up (f = 85); at s = 90 fingers 1 and 2 face each other along x.
  auto face = [&](const std::vector<Eigen::Isometry3d>& p, const char* b) -> Eigen::Vector3d {
    return p[h.link_index(b)].linear().col(1);
  };
  auto p0 = poses_for(h, deg(0, 85, 85, 85));
  EXPECT_VEC_NEAR(face(p0, "finger1_proximal"), Eigen::Vector3d(0, -1, 0), 1e-9);
  EXPECT_VEC_NEAR(face(p0, "finger2_proximal"), Eigen::Vector3d(0, -1, 0), 1e-9);
  EXPECT_VEC_NEAR(face(p0, "thumb_proximal"), Eigen::Vector3d(0, 1, 0), 1e-9);
  auto p90 = poses_for(h, deg(90, 85, 85, 0));
  EXPECT_VEC_NEAR(face(p90, "finger1_proximal"), Eigen::Vector3d(-1, 0, 0), 1e-9);
  EXPECT_VEC_NEAR(face(p90, "finger2_proximal"), Eigen::Vector3d(1, 0, 0), 1e-9);
  // Open hand (§1.4): the thumb's proximal y axis is (0, sin 5, cos 5).
  auto open = poses_for(h, deg(0, 0, 0, 0));
  EXPECT_VEC_NEAR(face(open, "thumb_proximal"), Eigen::Vector3d(0, std::sin(5 * kDeg), std::cos(5 * kDeg)), 1e-9);
}

TEST(Kinematics, FingersAreMirrorImagesForAnySpread) {
  const HandModel& h = barrett();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> s(0, 180), f(0, 144);
  for (int i = 0; i < 30; ++i) {
    const double sv = s(rng), fv = f(rng);
    const auto p = poses_for(h, deg(sv, fv, fv, 0));
    for (const char* link : {"knuckle", "proximal", "distal"}) {
      const Eigen::Vector3d a = origin(h, p, (std::string("finger1_") + link).c_str());
      const Eigen::Vector3d b = origin(h, p, (std::string("finger2_") + link).c_str());
      EXPECT_VEC_NEAR(a, Eigen::Vector3d(-b.x(), b.y(), b.z()), 1e-9);
    }
  }
}

TEST(Kinematics, PalmPoseComposes) {
  const HandModel& h = barrett();
  Eigen::Isometry3d palm = Eigen::Isometry3d::Identity();
  palm.rotate(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, -1, 0.5).normalized()));
  palm.translation() << 100, -20, 7;
  const auto local = poses_for(h, deg(30, 40, 50, 60));
  const auto world = poses_for(h, deg(30, 40, 50, 60), palm);
  for (int b = 0; b < h.num_links(); ++b) EXPECT_LT(((palm * local[b]).matrix() - world[b].matrix()).norm(), 1e-9);
  std::vector<Eigen::Isometry3d> out;
  EXPECT_THROW(h.link_poses(palm, Eigen::VectorXd::Zero(3), out), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Coupling and breakaway (§3.5).

TEST(Breakaway, WithoutContactTheDistalFollowsOneThird) {
  const HandModel& h = barrett();
  HandState s = h.initial_state(deg(0, 0, 0, 0));
  const int d1 = h.dof_index("finger1");
  const int prox = h.dof_joints(d1)[0], dist = h.dof_joints(d1)[1];
  for (double f = 0; f <= 144.0; f += 0.573) {
    h.advance(s, deg(0, f, f, f));
    EXPECT_NEAR(s.joints[prox], f * kDeg, 1e-12);
    EXPECT_NEAR(s.joints[dist], f * kDeg * 0.333333333, 1e-12);
    for (int j = 0; j < h.num_joints(); ++j) EXPECT_FALSE(s.breakaway[j]);
  }
  // Past the limit: clamped at 144 deg, distal 48 deg; then the DOF cannot close any further.
  h.advance(s, deg(0, 170, 170, 170));
  EXPECT_NEAR(s.dofs[d1], 144 * kDeg, 1e-12);
  EXPECT_NEAR(s.joints[dist], 48 * kDeg, 1e-6);
  EXPECT_FALSE(h.dof_can_close(s, d1));
}

TEST(Breakaway, StoppedProximalFreezesWhileTheDistalCloses) {
  const HandModel& h = barrett();
  const int d1 = h.dof_index("finger1"), sp = h.dof_index("spread");
  const int prox = h.dof_joints(d1)[0], dist = h.dof_joints(d1)[1];
  HandState s = h.initial_state(deg(30, 0, 0, 0));
  for (double f = 0; f <= 50.0; f += 1.0) h.advance(s, deg(30, f, f, f));
  h.stop_from_link(s, h.link_index("finger1_proximal"));
  EXPECT_TRUE(s.stopped[prox]);
  EXPECT_FALSE(s.stopped[dist]);
  EXPECT_TRUE(s.stopped[h.dof_joints(sp)[0]]);   // stopJointsFromLink walks back to the chain base
  EXPECT_FALSE(s.stopped[h.dof_joints(sp)[1]]);  // finger 2's knuckle is another chain
  EXPECT_TRUE(h.dof_can_close(s, d1));
  EXPECT_FALSE(h.dof_can_close(s, sp));  // rigid: one stopped joint holds the whole DOF
  for (double f = 51; f <= 200.0; f += 1.0) {
    h.advance(s, deg(60, f, f, f));
    const double fc = std::min(f, 144.0);
    EXPECT_NEAR(s.joints[prox], 50 * kDeg, 1e-12) << "proximal must stay frozen";
    EXPECT_NEAR(s.joints[dist], fc * kDeg * 0.333333333, 1e-12) << "distal keeps following DOF/3";
    EXPECT_TRUE(s.breakaway[prox]);
    EXPECT_FALSE(s.breakaway[dist]);
    EXPECT_NEAR(s.dofs[sp], 30 * kDeg, 1e-15) << "the spread must not move";
  }
  EXPECT_NEAR(s.dofs[d1], 144 * kDeg, 1e-12);
  EXPECT_LE(s.joints[dist], 48 * kDeg + 1e-9);
  EXPECT_FALSE(h.dof_can_close(s, d1));
  // Opening with a stopped joint: the whole DOF stays.
  h.advance(s, deg(30, 10, 10, 10));
  EXPECT_NEAR(s.dofs[d1], 144 * kDeg, 1e-12);
  EXPECT_NEAR(s.joints[dist], 48 * kDeg, 1e-6);
  // Finger 2 was never touched: it opens.
  EXPECT_NEAR(s.joints[h.dof_joints(h.dof_index("finger2"))[0]], 10 * kDeg, 1e-12);
}

TEST(Breakaway, StoppedDistalStopsTheFinger) {
  const HandModel& h = barrett();
  const int d3 = h.dof_index("thumb");
  const int prox = h.dof_joints(d3)[0], dist = h.dof_joints(d3)[1];
  HandState s = h.initial_state(deg(0, 0, 0, 0));
  for (double f = 0; f <= 70.0; f += 1.0) h.advance(s, deg(0, f, f, f));
  h.stop_from_link(s, h.link_index("thumb_distal"));
  EXPECT_TRUE(s.stopped[prox] && s.stopped[dist]);
  EXPECT_FALSE(h.dof_can_close(s, d3));
  const HandState before = s;
  h.advance(s, deg(0, 100, 100, 100));
  EXPECT_EQ(s.joints[prox], before.joints[prox]);
  EXPECT_EQ(s.joints[dist], before.joints[dist]);
  EXPECT_NEAR(s.dofs[d3], 70 * kDeg, 1e-15) << "a finished finger keeps its DOF value";
  EXPECT_FALSE(s.breakaway[prox] || s.breakaway[dist]);
  EXPECT_NEAR(s.joints[h.dof_joints(h.dof_index("finger1"))[0]], 100 * kDeg, 1e-12);  // others go on
}

TEST(Breakaway, PalmContactStopsNothingAndJointsForIsPure) {
  const HandModel& h = barrett();
  HandState s = h.initial_state(deg(10, 20, 30, 40));
  h.stop_from_link(s, 0);
  for (int j = 0; j < h.num_joints(); ++j) EXPECT_FALSE(s.stopped[j]);
  h.stop_from_link(s, h.link_index("finger2_proximal"));
  const HandState copy = s;
  Eigen::VectorXd q;
  h.joints_for(s, deg(10, 60, 60, 60), q);
  EXPECT_EQ(s.joints, copy.joints);
  EXPECT_EQ(s.dofs, copy.dofs);
  const int f2p = h.dof_joints(h.dof_index("finger2"))[0], f2d = h.dof_joints(h.dof_index("finger2"))[1];
  EXPECT_EQ(q[f2p], s.joints[f2p]);
  EXPECT_NEAR(q[f2d], 60 * kDeg / 3, 1e-8);
  EXPECT_NEAR(q[h.dof_joints(h.dof_index("thumb"))[0]], 60 * kDeg, 1e-12);
  EXPECT_THROW(h.stop_from_link(s, 9), std::invalid_argument);
  EXPECT_THROW(h.stop_from_link(s, -1), std::invalid_argument);
}

TEST(Breakaway, ReengagesOnceTheDofComesBackBelowIt) {
  const HandModel& h = barrett();
  const int d1 = h.dof_index("finger1");
  const int prox = h.dof_joints(d1)[0];
  HandState s = h.initial_state(deg(0, 40, 0, 0));
  h.stop_from_link(s, h.link_index("finger1_proximal"));
  h.advance(s, deg(0, 90, 0, 0));
  EXPECT_TRUE(s.breakaway[prox]);
  h.clear_stops(s);  // the contact went away
  h.advance(s, deg(0, 100, 0, 0));
  EXPECT_NEAR(s.joints[prox], 40 * kDeg, 1e-12) << "still left behind while the DOF is above it";
  h.advance(s, deg(0, 60, 0, 0));
  EXPECT_NEAR(s.joints[prox], 40 * kDeg, 1e-12);
  h.advance(s, deg(0, 30, 0, 0));
  EXPECT_NEAR(s.joints[prox], 30 * kDeg, 1e-12) << "re-engaged below its breakaway value";
  EXPECT_FALSE(s.breakaway[prox]);
}

TEST(Breakaway, LimitsAreNeverExceeded) {
  const HandModel& h = barrett();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 3.8);
  std::uniform_int_distribution<int> link(0, h.num_links() - 1), coin(0, 9);
  for (int run = 0; run < 50; ++run) {
    HandState s = h.initial_state(Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)));
    for (int step = 0; step < 40; ++step) {
      if (coin(rng) == 0) h.stop_from_link(s, link(rng));
      h.advance(s, Eigen::Vector4d(u(rng), u(rng), u(rng), u(rng)));
      for (int d = 0; d < h.num_dofs(); ++d) {
        EXPECT_GE(s.dofs[d], h.dofs()[d].min);
        EXPECT_LE(s.dofs[d], h.dofs()[d].max);
      }
      for (int j = 0; j < h.num_joints(); ++j) {
        const JointModel& jm = h.joints()[j];
        EXPECT_GE(s.joints[j], jm.min);
        EXPECT_LE(s.joints[j], jm.max);
        // A joint neither stopped nor left behind is rigidly coupled.
        if (!s.stopped[j] && !s.breakaway[j]) {
          const bool dof_blocked = [&] {
            for (int k : h.dof_joints(jm.dof))
              if (s.stopped[k]) return true;
            return false;
          }();
          if (!dof_blocked) EXPECT_NEAR(s.joints[j], jm.ratio * s.dofs[jm.dof], 1e-12);
        }
        if (s.breakaway[j]) EXPECT_LT(s.joints[j] / jm.ratio, s.dofs[jm.dof]);
      }
    }
  }
}

TEST(Breakaway, BadArguments) {
  const HandModel& h = barrett();
  EXPECT_THROW(h.initial_state(Eigen::VectorXd::Zero(3)), std::invalid_argument);
  EXPECT_THROW(h.initial_state(Eigen::Vector4d(0, NAN, 0, 0)), std::invalid_argument);
  HandState s = h.initial_state(Eigen::Vector4d::Zero());
  EXPECT_THROW(h.advance(s, Eigen::Vector4d(0, INFINITY, 0, 0)), std::invalid_argument);
  EXPECT_THROW(h.dof_can_close(s, 4), std::invalid_argument);
  HandState wrong;
  EXPECT_THROW(h.advance(wrong, Eigen::Vector4d::Zero()), std::invalid_argument);
  // Out-of-range values are clamped to the limits, as GraspIt! clamps a DOF's target.
  const HandState c = h.initial_state(Eigen::Vector4d(-1, 10, 0, 0));
  EXPECT_EQ(c.dofs[0], 0.0);
  EXPECT_NEAR(c.dofs[1], 144 * kDeg, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Geometry.

namespace {
// Independent of sqgrasp::is_convex: every vertex on the inner side of every face plane.
bool convex(const TriangleMesh& m) {
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)),
                          c = m.vertices.row(m.faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
      if (n.dot(m.vertices.row(v).transpose() - a) > 1e-9) return false;
  }
  return true;
}
}  // namespace

TEST(Geometry, PartsAreClosedOutwardConvexAndModest) {
  for (const LinkModel& b : barrett().links()) {
    ASSERT_FALSE(b.parts.empty()) << b.name;
    Eigen::Index faces = 0, verts = 0;
    for (size_t i = 0; i < b.parts.size(); ++i) {
      const MeshReport r = check_mesh(b.parts[i]);
      EXPECT_TRUE(r.ok()) << b.name << " part " << i << ": " << r.problem();
      EXPECT_EQ(r.euler_characteristic, 2) << b.name << " part " << i;
      EXPECT_TRUE(convex(b.parts[i])) << b.name << " part " << i;
      faces += b.parts[i].faces.rows();
      verts += b.parts[i].vertices.rows();
    }
    const MeshReport r = check_mesh(b.mesh);
    EXPECT_TRUE(r.ok()) << b.name << ": " << r.problem();
    EXPECT_EQ(b.mesh.faces.rows(), faces) << "mesh must be the parts concatenated";
    EXPECT_EQ(b.mesh.vertices.rows(), verts);
    EXPECT_GE(b.mesh.faces.rows(), 12);
    EXPECT_LE(b.mesh.faces.rows(), 400) << b.name;
  }
}

TEST(Geometry, BoundingBoxesMatchFacts) {
  // graspit-facts.md §1.7, each link in its own frame.
  struct Box {
    const char* link;
    Eigen::Vector3d lo, hi;
  };
  const Box boxes[] = {{"palm", {-44.5, -64.4, -82.9}, {44.5, 44.5, 12.8}},
                       {"finger1_knuckle", {-61.9, -33.5, -12.4}, {14.4, 13.8, 12.4}},
                       {"finger2_knuckle", {-61.9, -33.5, -12.4}, {14.4, 13.8, 12.4}},
                       {"finger1_proximal", {-84.0, -11.75, -9.5}, {7.7, 15.0, 9.35}},
                       {"thumb_proximal", {-84.0, -11.75, -9.5}, {7.7, 15.0, 9.35}},
                       {"finger2_distal", {-65.5, -9.1, -11.5}, {2.0, 10.7, 11.5}},
                       {"thumb_distal", {-65.5, -9.1, -11.5}, {2.0, 10.7, 11.5}}};
  const HandModel& h = barrett();
  for (const Box& b : boxes) {
    const TriangleMesh& m = h.links()[h.link_index(b.link)].mesh;
    const Eigen::Vector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
    EXPECT_LT((lo - b.lo).cwiseAbs().maxCoeff(), 2.0) << b.link << " min " << lo.transpose();
    EXPECT_LT((hi - b.hi).cwiseAbs().maxCoeff(), 2.0) << b.link << " max " << hi.transpose();
  }
}

TEST(Geometry, GraspingFacesAreFlatAndAtTheirHeights) {
  const HandModel& h = barrett();
  // Distal (§1.5): the inner face is the plane y = 10.73 of the link frame.
  const LinkModel& d = h.links()[h.link_index("finger1_distal")];
  EXPECT_NEAR(d.mesh.vertices.col(1).maxCoeff(), 10.73, 0.1);
  double xmin = 1e9, xmax = -1e9;
  for (const TriangleMesh& p : d.parts)
    for (Eigen::Index v = 0; v < p.vertices.rows(); ++v)
      if (std::abs(p.vertices(v, 1) - 10.73) < 1e-9) {
        xmin = std::min(xmin, p.vertices(v, 0));
        xmax = std::max(xmax, p.vertices(v, 0));
      }
  EXPECT_GT(xmax - xmin, 50.0) << "the flat face should run most of the link";
  EXPECT_LT(xmin, -42.2);  // covers the virtual contacts at x = -5.4 ... -42.2
  EXPECT_GT(xmax, -5.4);
  // Proximal: the faces whose normal is within 5 deg of +y form one plane, y in [13, 15], through the
  // virtual contacts (-19.9, 13.3) and (-51.1, 14.8).
  const LinkModel& p = h.links()[h.link_index("thumb_proximal")];
  int found = 0;
  for (const TriangleMesh& part : p.parts) {
    for (Eigen::Index f = 0; f < part.faces.rows(); ++f) {
      const Eigen::Vector3d a = part.vertices.row(part.faces(f, 0)), b = part.vertices.row(part.faces(f, 1)),
                            c = part.vertices.row(part.faces(f, 2));
      const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
      if (n.y() < std::cos(5 * kDeg)) continue;
      ++found;
      for (const Eigen::Vector3d& q : {a, b, c}) {
        EXPECT_GE(q.y(), 13.0 - 1e-9);
        EXPECT_LE(q.y(), 15.0 + 1e-9);
      }
      for (const Eigen::Vector3d& vc : {Eigen::Vector3d(-19.9, 13.3, 0), Eigen::Vector3d(-51.1, 14.8, 0)})
        EXPECT_LT(std::abs(n.dot(vc - a)), 0.1) << "virtual contact off the face plane";
      EXPECT_NEAR(n.x(), 0.046, 0.01);
    }
  }
  EXPECT_GE(found, 2);
}

namespace {
using Bvh = fcl::BVHModel<fcl::OBBRSSd>;
std::shared_ptr<Bvh> bvh(const TriangleMesh& m) {
  auto g = std::make_shared<Bvh>();
  std::vector<fcl::Vector3d> pts;
  std::vector<fcl::Triangle> tris;
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i) pts.emplace_back(m.vertices.row(i).transpose());
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) tris.emplace_back(m.faces(f, 0), m.faces(f, 1), m.faces(f, 2));
  g->beginModel();
  g->addSubModel(pts, tris);
  g->endModel();
  return g;
}

// FCL's verdict on link pair (a, b) at the given poses: colliding, and the distance when apart.
std::pair<bool, double> fcl_pair(const HandModel& h, const std::vector<Eigen::Isometry3d>& p, int a, int b) {
  fcl::CollisionObjectd oa(bvh(h.links()[a].mesh), p[a]), ob(bvh(h.links()[b].mesh), p[b]);
  fcl::CollisionRequestd creq;
  fcl::CollisionResultd cres;
  fcl::collide(&oa, &ob, creq, cres);
  fcl::DistanceRequestd dreq;
  fcl::DistanceResultd dres;
  fcl::distance(&oa, &ob, dreq, dres);
  return {cres.isCollision(), dres.min_distance};
}
}  // namespace

TEST(Geometry, OpenHandHasNoSelfCollision) {
  const HandModel& h = barrett();
  // The open hand at the paper's preshapes: spread 0, 60, 90 and 180 (fingers 0).
  for (double spread : {0.0, 60.0, 90.0, 180.0}) {
    const auto p = poses_for(h, deg(spread, 0, 0, 0));
    for (const auto& [a, b] : h.self_collision_pairs()) {
      const auto [hit, dist] = fcl_pair(h, p, a, b);
      EXPECT_FALSE(hit) << h.links()[a].name << " vs " << h.links()[b].name << " at spread " << spread;
      EXPECT_GT(dist, 0.5) << h.links()[a].name << " vs " << h.links()[b].name << " at spread " << spread;
    }
  }
  // And FCL does see the collision it should: the thumb closed all the way runs into the palm
  // (§1.4: "would go through the palm").
  const auto closed = poses_for(h, deg(0, 0, 0, 144));
  EXPECT_TRUE(fcl_pair(h, closed, 0, h.link_index("thumb_distal")).first);
}

TEST(Geometry, KnucklesStandAboveThePalmFaceOutsideIt) {
  // §1.7: at s = 0 the knuckles occupy x +-(12.6 to 37.4), y -11.9 to 64.4, z -34.5 to 12.8.
  const HandModel& h = barrett();
  const auto p = poses_for(h, deg(0, 0, 0, 0));
  for (const char* k : {"finger1_knuckle", "finger2_knuckle"}) {
    const TriangleMesh w = transformed(h.links()[h.link_index(k)].mesh, p[h.link_index(k)]);
    const Eigen::Vector3d lo = w.vertices.colwise().minCoeff(), hi = w.vertices.colwise().maxCoeff();
    const double sx = k[6] == '1' ? 1.0 : -1.0;
    EXPECT_NEAR(std::min(sx * lo.x(), sx * hi.x()), 12.6, 0.5) << k;
    EXPECT_NEAR(std::max(sx * lo.x(), sx * hi.x()), 37.4, 0.5) << k;
    EXPECT_NEAR(lo.y(), -11.9, 0.5);
    EXPECT_NEAR(hi.y(), 64.4, 0.5);
    EXPECT_NEAR(lo.z(), -34.5, 0.5);
    EXPECT_NEAR(hi.z(), 12.8, 0.5);
    // Nothing of the knuckle rises above the palm face where the face is (|y| <= 26.5).
    for (Eigen::Index v = 0; v < w.vertices.rows(); ++v)
      if (std::abs(w.vertices(v, 1)) < 26.5 - 1e-9) EXPECT_LE(w.vertices(v, 2), 0.0);
  }
}

// ---------------------------------------------------------------------------------------------
// Files: a second hand, the shipped-file lookup, and bad files.

TEST(HandFile, SecondHandLoadsAndMoves) {
  const HandModel h = HandModel::load(std::string(SQGRASP_TEST_DATA_DIR) + "/two_finger.json");
  EXPECT_EQ(h.name(), "two_finger");
  ASSERT_EQ(h.num_dofs(), 2);
  ASSERT_EQ(h.num_joints(), 4);
  ASSERT_EQ(h.num_links(), 5);
  EXPECT_VEC_NEAR(h.approach_direction(), Eigen::Vector3d(0, 0, 1), 1e-15);  // normalised from (0, 0, 2)
  EXPECT_VEC_NEAR(h.approach_point(), Eigen::Vector3d(0, 0, 5), 1e-15);
  // Tightest limits through negative ratios: grip [0, 90], tip [0, 45 / 0.5] = [0, 90] (file says 120).
  EXPECT_NEAR(h.dofs()[0].max, 90 * kDeg, 1e-12);
  EXPECT_NEAR(h.dofs()[1].max, 90 * kDeg, 1e-12);
  EXPECT_EQ(h.links()[0].material, Material::Metal);
  EXPECT_EQ(h.links()[h.link_index("left_distal")].material, Material::Rubber);
  // Planar FK by hand: each finger closes toward x = 0 in the x-z plane.
  for (double g : {0.0, 20.0, 45.0, 90.0}) {
    for (double t : {0.0, 30.0, 90.0}) {
      const Eigen::VectorXd dofs = Eigen::Vector2d(g, t) * kDeg;
      const auto p = poses_for(h, dofs);
      const double a1 = g * kDeg, a2 = (g + t / 2) * kDeg;
      const Eigen::Vector3d lj(-20 + 40 * std::sin(a1), 0, 40 * std::cos(a1));
      const Eigen::Vector3d lt = lj + Eigen::Vector3d(30 * std::sin(a2), 0, 30 * std::cos(a2));
      EXPECT_VEC_NEAR(origin(h, p, "left_proximal"), lj, 1e-9);
      EXPECT_VEC_NEAR(origin(h, p, "left_distal"), lt, 1e-9);
      EXPECT_VEC_NEAR(origin(h, p, "right_proximal"), Eigen::Vector3d(-lj.x(), 0, lj.z()), 1e-9);
      EXPECT_VEC_NEAR(origin(h, p, "right_distal"), Eigen::Vector3d(-lt.x(), 0, lt.z()), 1e-9);
    }
  }
  // Rule "all" minus the listed pairs.
  EXPECT_FALSE(h.collides(0, h.link_index("left_proximal")));
  EXPECT_TRUE(h.collides(0, h.link_index("left_distal")));
  EXPECT_FALSE(h.collides(h.link_index("right_proximal"), h.link_index("right_distal")));
  EXPECT_TRUE(h.collides(h.link_index("left_distal"), h.link_index("right_distal")));
  EXPECT_EQ(h.self_collision_pairs().size(), 10u - 4u);
  // Breakaway through a negative ratio: left proximal stopped, the rest of the grip goes on.
  HandState s = h.initial_state(Eigen::Vector2d(10, 0) * kDeg);
  h.stop_from_link(s, h.link_index("left_proximal"));
  h.advance(s, Eigen::Vector2d(50, 0) * kDeg);
  const int lp = h.links()[h.link_index("left_proximal")].joint, rp = h.links()[h.link_index("right_proximal")].joint;
  EXPECT_NEAR(s.joints[lp], -10 * kDeg, 1e-12);
  EXPECT_NEAR(s.joints[rp], 50 * kDeg, 1e-12);
  EXPECT_TRUE(s.breakaway[lp]);
  EXPECT_FALSE(s.breakaway[rp]);
  EXPECT_TRUE(h.dof_can_close(s, 0));
  for (const LinkModel& b : h.links()) EXPECT_TRUE(check_mesh(b.mesh).ok()) << b.name;
}

TEST(HandFile, MissingFileIsAnError) {
  // Where the shipped hand comes from is tested in test_hand_lookup.cpp.
  EXPECT_THROW(HandModel::load("/nonexistent/hand.json"), std::invalid_argument);
}

TEST(HandFile, BadFilesNameTheField) {
  const std::string ok = read(std::string(SQGRASP_TEST_DATA_DIR) + "/two_finger.json");
  ASSERT_NO_THROW(HandModel::from_json_text(ok));
  const std::string barrett_text = read(std::string(SQGRASP_HANDS_DIR) + "/barrett.json");
  struct Case {
    std::string text, expect;
  };
  const Case cases[] = {
      {with(barrett_text, "\"a\": 50, \"alpha_deg\": 90", "\"a\": \"x\", \"alpha_deg\": 90"),
       "chains[1].joints[0].a: expected a number, got \"x\""},
      {"{\"name\": \"x\", ", "invalid JSON"},
      {"[1, 2]", "expected an object"},
      {with(ok, "\"theta_offset_deg\": 90, \"d\": 0, \"a\": 40, \"alpha_deg\": 0, \"min_deg\": -90",
            "\"theta_offset_deg\": 90, \"a\": 40, \"alpha_deg\": 0, \"min_deg\": -90"),
       "chains[0].joints[0].d: missing required field"},
      {with(ok, "\"name\": \"tip\", \"type\": \"rigid\"", "\"name\": \"tip\", \"type\": \"soft\""),
       "dofs[1].type: DOF type \"soft\" is unknown"},
      {with(ok, "{\"name\": \"tip\",",
            "{\"name\": \"unused\", \"type\": \"rigid\", \"min_deg\": 0, \"max_deg\": 1, "
            "\"close_velocity\": 0},\n    {\"name\": \"tip\","),
       "dofs[1]: DOF \"unused\" is driven by no joint"},
      {with(ok, "\"min_deg\": 0, \"max_deg\": 45,", "\"min_deg\": 50, \"max_deg\": 45,"),
       "chains[1].joints[1]: min_deg = 50 > max_deg = 45"},
      {with(ok, "\"name\": \"palm\", \"material\": \"metal\"", "\"name\": \"palm\", \"material\": \"steel\""),
       "palm.material: material = \"steel\" is unknown"},
      {with(ok, "\"dof\": \"grip\", \"theta_offset_deg\": 90", "\"dof\": \"grap\", \"theta_offset_deg\": 90"),
       "chains[1].joints[0].dof: DOF \"grap\" is not in dofs"},
      {with(ok, "\"dof\": \"grip\", \"ratio\": -1", "\"dof\": \"grip\", \"ratio\": 0"),
       "chains[0].joints[0].ratio: expected a non-zero coupling ratio"},
      {with(ok, "\"dof\": \"grip\", \"ratio\": -1, \"theta_offset_deg\"",
            "\"dof\": \"grip\", \"ratio\": -1, \"theta_ofset_deg\""),
       "chains[0].joints[0].theta_ofset_deg: unknown field"},
      {with(ok, "[[-30, -5], [0, -5], [4, 0], [0, 5], [-30, 5]]}]}}\n     ]},\n    {\"name\": \"right\"",
            "[[-30, -5], [0, -5], [-4, 0], [0, 5], [-30, 5]]}]}}\n     ]},\n    {\"name\": \"right\""),
       "chains[0].joints[1].link.parts[0].polygon: polygon (5 points) is not a convex polygon"},
      {with(ok, "\"radius\": 30", "\"radius\": -30"), "palm.parts[0]: radius = -30 is out of range"},
      {with(ok,
            "{\"type\": \"box\", \"min\": [-40, -5, -8], \"max\": [0, 5, 8]}]}},\n       {\"dof\": \"tip\", \"ratio\": "
            "0.5",
            "{\"type\": \"sphere\", \"min\": [-40, -5, -8], \"max\": [0, 5, 8]}]}},\n       {\"dof\": \"tip\", "
            "\"ratio\": 0.5"),
       "chains[1].joints[0].link.parts[0].type: part type \"sphere\" is unknown"},
      {with(ok, "\"name\": \"right_distal\"", "\"name\": \"left_distal\""),
       "chains[1].joints[1].link.name: link name \"left_distal\" is used twice"},
      {with(ok, "[\"palm\", \"left_proximal\"]", "[\"palm\", \"left_thumb\"]"),
       "self_collision.disable[0][1]: link \"left_thumb\" is not a link of this hand"},
      {with(ok, "\"rule\": \"all\"", "\"rule\": \"some\""), "self_collision.rule: rule \"some\" is unknown"},
      {with(ok, "\"min_deg\": 0, \"max_deg\": 120", "\"min_deg\": 100, \"max_deg\": 120"),
       "dofs[1]: DOF \"tip\" has no range left"},
      {with(ok, "\"direction\": [0, 0, 2]", "\"direction\": [0, 0, 0]"),
       "approach.direction: expected a non-zero direction"},
      {with(barrett_text, "\"shape\": \"knuckle\"}},\n       {\"dof\": \"finger2\"",
            "\"shape\": \"knuckel\"}},\n       {\"dof\": \"finger2\""),
       "chains[1].joints[0].link.shape: shape \"knuckel\" is not defined in shapes"},
      {with(ok, "{\"translate\": [20, 0, 0]}", "{\"translate\": [20, 0]}"),
       "chains[1].base[0].translate: expected an array of 3 numbers, got [20,0]"},
      {with(ok, "\"segments\": 16", "\"segments\": 16.5"), "palm.parts[0].segments: expected an integer, got 16.5"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of(c.text);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "want \"" << c.expect << "\"\n got \"" << e << "\"";
  }
  // Errors from a file name the file too.
  EXPECT_NE(error_of(cases[0].text).find("(in test.json)"), std::string::npos);
}
