// Dynamic validation (issue 20): exact mass properties, the Bullet world's friction against Coulomb's
// law (a box squeezed between two pads holds below 2 mu N and slips above), rest without drift, hinge
// limits, and the Barrett protocol: a power grasp on the sphere holds in all six directions, a grasp
// with no contact never does, results identical on any thread count, bad options refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "detail/bullet_world.hpp"
#include "sqgrasp/dynamics.hpp"
#include "sqgrasp/mass_properties.hpp"
#include "sqgrasp/primitives.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;
using detail::BulletWorld;
using detail::PreparedBody;

namespace {
constexpr double kPi = 3.14159265358979323846;

std::shared_ptr<const HandModel> barrett() {
  static auto hand = std::make_shared<const HandModel>(HandModel::barrett());
  return hand;
}

TriangleMesh box(double hx, double hy, double hz) { return box_mesh({-hx, -hy, -hz}, {hx, hy, hz}); }

PreparedBody solid(const TriangleMesh& m, double density = 1000.0) {
  return detail::prepare_solid(m, density, 0.5, 0.5);
}

Eigen::Isometry3d at(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() << x, y, z;
  return t;
}

}  // namespace

TEST(MassProperties, BoxIsExact) {
  // A 40 x 60 x 100 mm box, turned and moved: volume, centre and R I R^T of the textbook inertia.
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  pose.translation() << 300, -200, 1000;
  const MassProperties mp = mass_properties(transformed(box(20, 30, 50), pose));
  const double v = 40.0 * 60.0 * 100.0;
  EXPECT_NEAR(mp.volume, v, 1e-9 * v);
  EXPECT_NEAR((mp.center - pose.translation()).norm(), 0.0, 1e-9);
  Eigen::Matrix3d local = Eigen::Vector3d(v * (60 * 60 + 100 * 100) / 12.0, v * (40 * 40 + 100 * 100) / 12.0,
                                          v * (40 * 40 + 60 * 60) / 12.0)
                              .asDiagonal();
  const Eigen::Matrix3d expected = pose.linear() * local * pose.linear().transpose();
  EXPECT_LT((mp.inertia - expected).norm(), 1e-8 * expected.norm());
}

TEST(MassProperties, SphereMeshConvergesToTheBall) {
  // The paper's sphere mesh is inscribed: its volume and inertia approach 4/3 pi r^3 and 2/5 m r^2 from below.
  const TriangleMesh m = Superquadric(1, 1).mesh(101);
  const MassProperties mp = mass_properties(m);
  const double r = 90.0, v = 4.0 / 3.0 * kPi * r * r * r;
  EXPECT_LT(mp.volume, v);
  EXPECT_GT(mp.volume, 0.995 * v);
  EXPECT_NEAR(mp.inertia(0, 0), 0.4 * v * r * r, 0.01 * 0.4 * v * r * r);
  EXPECT_NEAR(mp.inertia(0, 0), mp.inertia(1, 1), 1e-3 * mp.inertia(0, 0));
  EXPECT_LT(mp.center.norm(), 1e-9);
}

TEST(MassProperties, RefusesAnInwardMesh) {
  TriangleMesh m = box(1, 1, 1);
  m.faces.col(1).swap(m.faces.col(2));
  EXPECT_THROW(mass_properties(m), std::invalid_argument);
}

TEST(MassProperties, ConvexityDefect) {
  EXPECT_LT(convexity_defect(box(10, 10, 10)), 1e-12);
  EXPECT_LT(convexity_defect(Superquadric(1, 1).mesh(25)), 1e-9);
  // Two boxes 30 mm apart: the far box lies 30 + 20 mm outside the near box's facing plane.
  const TriangleMesh two = concatenate({box(10, 10, 10), transformed(box(10, 10, 10), at(50, 0, 0))});
  EXPECT_NEAR(convexity_defect(two), 50.0, 1e-9);
}

TEST(BulletWorld, BoxBetweenPadsHoldsBelowTwoMuN) {
  // Coulomb: a box pressed between two pads with normal force N (each face mu) holds a load W < 2 mu N
  // and slides for W > 2 mu N. One pad is fixed, the other free to slide along x only and pushed with N.
  const double mu = 0.5, n_force = 10.0, limit = 2.0 * mu * n_force;
  auto run = [&](double load) {
    BulletWorld w(1.0 / 500.0, 50);
    const int obj = w.add_body(solid(box(20, 20, 20)), Eigen::Isometry3d::Identity(), true, 1.0, 2, 1);
    w.add_body(solid(box(5, 30, 30)), at(-25.5, 0, 0), false, mu, 1, 2);
    const int pad = w.add_body(solid(box(5, 30, 30)), at(25.5, 0, 0), true, mu, 1, 2);
    w.set_factors(pad, {1, 0, 0}, {0, 0, 0});
    for (int s = 0; s < 100; ++s) {  // let the squeeze settle before loading
      w.apply_force(pad, {-n_force, 0, 0});
      w.step();
    }
    const Eigen::Vector3d c0 = w.center_of_mass(obj);
    for (int s = 0; s < 250; ++s) {
      w.apply_force(pad, {-n_force, 0, 0});
      w.apply_force(obj, {0, 0, load});
      w.step();
    }
    return (w.center_of_mass(obj) - c0).norm();
  };
  EXPECT_LT(run(0.95 * limit), 0.5);   // mm over 0.5 s: held
  EXPECT_GT(run(1.05 * limit), 20.0);  // (W - 2 mu N) / m = 7.8 m/s^2: ~1 m in 0.5 s; any clear slide will do
}

TEST(BulletWorld, SkippingSeparatedPairsChangesNoBit) {
  // The narrow phase skips pairs a plane proves apart; Bullet's own query on every pair must give the
  // same world, bit for bit: a box squeezed between pads and pushed sideways, a plate and a two-part
  // (compound) body near it but out of reach, and a block that falls onto it (apart, then touching).
  auto run = [](bool skip, long* skipped) {
    BulletWorld w(1.0 / 500.0, 50, skip);
    std::vector<int> bodies;
    bodies.push_back(w.add_body(solid(box(20, 20, 20)), Eigen::Isometry3d::Identity(), true, 1.0, 2, 1));
    bodies.push_back(w.add_body(solid(box(5, 30, 30)), at(-25.5, 0, 0), false, 0.5, 1, 2));
    const int pad = w.add_body(solid(box(5, 30, 30)), at(25.5, 0, 0), true, 0.5, 1, 2);
    bodies.push_back(pad);
    bodies.push_back(w.add_body(solid(box(40, 40, 2)), at(0, 0, -30), false, 0.5, 1, 2));  // 8 mm below
    const TriangleMesh a = box_mesh({-10, 28, -10}, {0, 34, 10}), b = box_mesh({0, 28, -10}, {10, 34, 10});
    TriangleMesh both = a;
    both.vertices.conservativeResize(a.vertices.rows() + b.vertices.rows(), 3);
    both.vertices.bottomRows(b.vertices.rows()) = b.vertices;
    both.faces.conservativeResize(a.faces.rows() + b.faces.rows(), 3);
    both.faces.bottomRows(b.faces.rows()) = b.faces.array() + static_cast<int>(a.vertices.rows());
    bodies.push_back(w.add_body(detail::prepare_convex_parts({a, b}, both, 1000.0, 0.5), Eigen::Isometry3d::Identity(),
                                false, 0.5, 1, 2));                                    // 8 mm beyond the +y face
    const int block = w.add_body(solid(box(5, 5, 5)), at(0, 0, 40), true, 0.5, 1, 2);  // falls 15 mm
    bodies.push_back(block);
    w.set_factors(pad, {1, 0, 0}, {0, 0, 0});
    for (int s = 0; s < 300; ++s) {
      w.apply_force(pad, {-10.0, 0, 0});
      if (s >= 100) w.apply_force(bodies[0], {0, 2.0, 1.0});
      w.apply_force(block, {0, 0, -0.005});  // 5 m/s^2: lands after ~40 steps
      w.step();
    }
    EXPECT_TRUE(w.touching(block, 1.0));  // it came into reach
    *skipped = w.skipped_queries();
    std::vector<Eigen::Isometry3d> poses;
    for (int i : bodies) poses.push_back(w.pose(i));
    return poses;
  };
  long skipped = 0, none = 0;
  const auto with = run(true, &skipped), without = run(false, &none);
  EXPECT_GT(skipped, 300);  // the plate, both parts and the falling block, most steps
  EXPECT_EQ(none, 0);
  for (size_t i = 0; i < with.size(); ++i)
    EXPECT_TRUE(with[i].matrix() == without[i].matrix()) << "body " << i << "\n"
                                                         << with[i].matrix() << "\n"
                                                         << without[i].matrix();
}

TEST(BulletWorld, RestingBoxDoesNotDrift) {
  // A 60 mm cube resting on a fixed slab under its weight for 2 s: within 0.1 mm, and its kinetic
  // energy does not grow (no energy from the contact solver).
  BulletWorld w(1.0 / 500.0, 50);
  const PreparedBody cube = solid(box(30, 30, 30));
  w.add_body(solid(box(100, 100, 5)), at(0, 0, -5.5), false, 0.2, 1, 2);
  const int obj = w.add_body(cube, at(0, 0, 30.5), true, 1.0, 2, 1);
  const Eigen::Vector3d weight(0, 0, -cube.mass * 9.81);
  for (int s = 0; s < 100; ++s) {
    w.apply_force(obj, weight);
    w.step();
  }
  const Eigen::Vector3d c0 = w.center_of_mass(obj);
  double first = 0, last = 0;
  for (int s = 0; s < 1000; ++s) {
    w.apply_force(obj, weight);
    w.step();
    (s < 500 ? first : last) = std::max(s < 500 ? first : last, w.kinetic_energy(obj));
    ASSERT_LT((w.center_of_mass(obj) - c0).norm(), 0.1) << "step " << s;
  }
  EXPECT_LE(last, first + 1e-9);
}

TEST(BulletWorld, HingeTurnsAboutPlusZWithinItsLimits) {
  // A torque about the hinge's +z turns the child the positive way and stops at the upper limit.
  BulletWorld w(1.0 / 500.0, 50);
  const int base = w.add_body(solid(box(10, 10, 10)), Eigen::Isometry3d::Identity(), false, 1.0, 1, 0);
  const int arm = w.add_body(solid(box(30, 5, 5)), at(40, 0, 0), true, 1.0, 1, 0);
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear() = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()).toRotationMatrix();  // +z tilted
  frame.translation() << 10, 0, 0;
  const int h = w.add_hinge(base, arm, frame, -0.2, 0.5);
  for (int s = 0; s < 1000; ++s) {
    w.apply_torque(arm, 0.05 * w.hinge_axis(h));
    w.step();
  }
  EXPECT_NEAR(w.hinge_angle(h), 0.5, 0.02);
  for (int s = 0; s < 1000; ++s) {
    w.apply_torque(arm, -0.05 * w.hinge_axis(h));
    w.step();
  }
  EXPECT_NEAR(w.hinge_angle(h), -0.2, 0.02);
  // A velocity motor turns it the same way as its velocity's sign: +0.5 rad/s for 0.6 s from -0.2.
  w.set_hinge_motor(h, 0.5, 0.05);
  for (int s = 0; s < 300; ++s) w.step();
  EXPECT_NEAR(w.hinge_angle(h), 0.1, 0.03);
}

TEST(BulletWorld, SliderTravelsAlongPlusZWithinItsLimitsAndItsMotorPushesWithItsForce) {
  // A slider along a tilted +z: a force along the axis moves the child to the upper limit, the other
  // way to the lower; a motor limited to F accelerates the free child at F / m (x = F t^2 / 2 m while
  // below its speed), then travels at its speed.
  BulletWorld w(1.0 / 500.0, 50);
  const int base = w.add_body(solid(box(10, 10, 10)), Eigen::Isometry3d::Identity(), false, 1.0, 1, 0);
  const PreparedBody block = solid(box(5, 5, 5));  // 1 cm^3 of water: 1 g
  const int child = w.add_body(block, at(0, 0, 30), true, 1.0, 1, 0);
  Eigen::Isometry3d frame = Eigen::Isometry3d::Identity();
  frame.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix();
  frame.translation() << 0, 0, 30;
  const int s = w.add_slider(base, child, frame, -5.0, 8.0);
  EXPECT_NEAR((w.slider_axis(s) - frame.linear().col(2)).norm(), 0.0, 1e-12);
  for (int i = 0; i < 500; ++i) {
    w.apply_force(child, 0.01 * w.slider_axis(s));
    w.step();
  }
  EXPECT_NEAR(w.slider_position(s), 8.0, 0.05);
  for (int i = 0; i < 500; ++i) {
    w.apply_force(child, -0.01 * w.slider_axis(s));
    w.step();
  }
  EXPECT_NEAR(w.slider_position(s), -5.0, 0.05);
  // A fresh slider, at rest mid-travel (Bullet lifts a motor's force limit while its joint is at a
  // limit): a 1 mN motor on the 1 g block (1 m/s^2) for 0.1 s, its speed 200 mm/s never reached: 5 mm.
  BulletWorld w2(1.0 / 500.0, 50);
  const int base2 = w2.add_body(solid(box(10, 10, 10)), Eigen::Isometry3d::Identity(), false, 1.0, 1, 0);
  const int child2 = w2.add_body(block, at(0, 0, 30), true, 1.0, 1, 0);
  const int s2 = w2.add_slider(base2, child2, frame, -50.0, 50.0);
  w2.set_slider_motor(s2, 200.0, 1e-3);
  for (int i = 0; i < 50; ++i) w2.step();
  EXPECT_NEAR(w2.slider_position(s2), 0.5 * 1000.0 * 0.1 * 0.1, 0.25);
  // A strong motor: its speed, 20 mm/s for 0.2 s more (within one 2 ms step at the 100 mm/s it had).
  w2.set_slider_motor(s2, 20.0, 10.0);
  const double from = w2.slider_position(s2);
  for (int i = 0; i < 100; ++i) w2.step();
  EXPECT_NEAR(w2.slider_position(s2) - from, 4.0, 0.25);
}

TEST(BulletWorld, CoupledJointsMoveInTheirRatios) {
  // Two sliders on a fixed base and a hinge, coupled by ratios 1 : 2 (sliders, mm) and 1 : 0.05
  // (slider mm : hinge rad): a force on one slider's child moves all three in those ratios.
  BulletWorld w(1.0 / 500.0, 50);
  const int base = w.add_body(solid(box(10, 10, 10)), Eigen::Isometry3d::Identity(), false, 1.0, 1, 0);
  const int a = w.add_body(solid(box(5, 5, 5)), at(30, 0, 0), true, 1.0, 1, 0);
  const int b = w.add_body(solid(box(5, 5, 5)), at(-30, 0, 0), true, 1.0, 1, 0);
  const int c = w.add_body(solid(box(20, 3, 3)), at(0, 50, 0), true, 1.0, 1, 0);
  Eigen::Isometry3d fa = at(30, 0, 0), fb = at(-30, 0, 0), fc = at(-20, 50, 0);
  fa.linear() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();   // +z -> +x
  fb.linear() = Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();  // +z -> -x
  const int sa = w.add_slider(base, a, fa, -50, 50), sb = w.add_slider(base, b, fb, -50, 50);
  const int hc = w.add_hinge(base, c, fc, -1, 1);
  w.couple({true, sa, 1.0}, {true, sb, 2.0});
  w.couple({true, sa, 1.0}, {false, hc, 0.05});
  for (int i = 0; i < 250; ++i) {
    w.apply_force(a, 0.002 * w.slider_axis(sa));
    w.step();
  }
  const double qa = w.slider_position(sa);
  EXPECT_GT(qa, 2.0);
  EXPECT_NEAR(w.slider_position(sb), 2.0 * qa, 0.02 * qa);
  EXPECT_NEAR(w.hinge_angle(hc), 0.05 * qa, 0.02 * 0.05 * qa);
  // Its parent must not move on its own: a dynamic parent is refused.
  const int d = w.add_body(solid(box(5, 5, 5)), at(0, 0, 80), true, 1.0, 1, 0);
  const int sd = w.add_slider(a, d, at(0, 0, 80), -5, 5);
  EXPECT_THROW(w.couple({true, sa, 1.0}, {true, sd, 1.0}), std::invalid_argument);
}

namespace {
std::shared_ptr<GraspTester> sphere_tester() {
  static auto t = std::make_shared<GraspTester>(
      barrett(), std::make_shared<GraspObject>(Superquadric(1, 1).mesh(25), Material::Metal));
  return t;
}
// A power grasp: the palm on the sphere, all three fingers around it (spread 1 rad; the palm and each distal link
// touch).
GraspResult sphere_power_grasp() { return sphere_tester()->test(GraspRequest{{90, 0, 0}, {1, 0, 0}, 0.0, 1.0}); }
}  // namespace

TEST(DynamicValidator, SpherePowerGraspHoldsInAllSixDirections) {
  const GraspResult g = sphere_power_grasp();
  ASSERT_EQ(g.status, GraspStatus::Ok);
  EXPECT_EQ(g.link_mask & 0b101001001u, 0b101001001u);  // the palm and the three distal links
  const DynamicValidator v(*sphere_tester());
  EXPECT_TRUE(v.object_is_convex());
  EXPECT_NEAR(v.object_mass(), 1000.0 * mass_properties(sphere_tester()->object().mesh()).volume * 1e-9, 1e-12);
  const DynamicsResult r = v.validate(g);
  EXPECT_EQ(r.outcome, DynamicOutcome::Held) << outcome_name(r.outcome) << " in phase " << r.phase;
  EXPECT_EQ(r.phase, 6);
  EXPECT_LT(r.displacement, 20.0);
}

TEST(DynamicValidator, PhasesEndAtRestWithTheFullRunsOutcome) {
  // A constant-load phase ends once every body has been at rest for rest_time (10 steps): the sphere's
  // power grasp is held as in the full protocol, in fewer steps but at least 11 per phase, and the
  // object ends within 1 mm and 0.5 deg of where the full run leaves it (the drift bound at rest).
  const GraspResult g = sphere_power_grasp();
  DynamicsOptions full;
  full.rest_time = 0.0;
  const DynamicsResult a = DynamicValidator(*sphere_tester(), full).validate(g);
  const DynamicsResult b = DynamicValidator(*sphere_tester()).validate(g);
  ASSERT_EQ(a.outcome, DynamicOutcome::Held);
  EXPECT_EQ(b.outcome, DynamicOutcome::Held) << outcome_name(b.outcome) << " in phase " << b.phase;
  EXPECT_EQ(a.steps, 150 + 6 * 250);
  EXPECT_LT(b.steps, a.steps);
  EXPECT_GE(b.steps, 7 * 11);
  EXPECT_NEAR(b.displacement, a.displacement, 1.0);
  EXPECT_NEAR(b.rotation, a.rotation, 0.5 * kPi / 180);
}

TEST(DynamicValidator, NoContactNeverHolds) {
  // The open hand 300 mm away from the sphere, facing away: the fingers close on nothing.
  const DynamicValidator v(*sphere_tester());
  Eigen::Isometry3d palm = Eigen::Isometry3d::Identity();
  palm.translation() << 400, 0, 0;
  const DynamicsResult r = v.validate(palm, Eigen::VectorXd::Zero(barrett()->num_joints()));
  EXPECT_FALSE(r.held());
  EXPECT_EQ(r.outcome, DynamicOutcome::LostContact);
  GraspResult missed;
  missed.status = GraspStatus::NoContact;
  EXPECT_EQ(v.validate(missed).outcome, DynamicOutcome::NotRun);
}

TEST(DynamicValidator, IdenticalOnAnyThreadCount) {
  std::vector<Eigen::Isometry3d> poses;
  std::vector<Eigen::VectorXd> joints;
  std::vector<char> ok;
  const double pts[4][3] = {{90, 0, 0}, {0, 90, 0}, {0, 0, 90}, {63.6, 63.6, 0}};
  for (int i = 0; i < 4; ++i) {
    const Eigen::Vector3d p(pts[i][0], pts[i][1], pts[i][2]);
    const GraspResult g = sphere_tester()->test(GraspRequest{p, p.normalized(), 0.3 * i, 0.2 * i});
    poses.push_back(g.palm_pose);
    joints.push_back(g.joints);
    ok.push_back(g.status == GraspStatus::Ok);
  }
  DynamicsOptions o;
  o.phase_time = 0.2;
  const DynamicValidator v(*sphere_tester(), o);
  const auto one = v.validate_many(poses, joints, ok, 1);
  const auto two = v.validate_many(poses, joints, ok, 2);
  for (size_t i = 0; i < one.size(); ++i) {
    EXPECT_EQ(one[i].outcome, two[i].outcome);
    EXPECT_EQ(one[i].steps, two[i].steps);
    EXPECT_EQ(std::memcmp(&one[i].displacement, &two[i].displacement, sizeof(double)), 0);
    EXPECT_EQ(std::memcmp(&one[i].rotation, &two[i].rotation, sizeof(double)), 0);
  }
}

TEST(DynamicValidator, RefusesBadOptionsByName) {
  // Each case sets one option out of its range on the defaults; the error must name that option.
  using Set = void (*)(DynamicsOptions&);
  const std::vector<std::pair<std::string, Set>> cases = {
      {"density", [](DynamicsOptions& o) { o.density = -1; }},
      {"time_step", [](DynamicsOptions& o) { o.time_step = 0; }},
      {"solver_iterations", [](DynamicsOptions& o) { o.solver_iterations = 0; }},
      {"link_mass_ratio", [](DynamicsOptions& o) { o.link_mass_ratio = -1; }},
      {"shake_frequency", [](DynamicsOptions& o) { o.shake_frequency = 0; }},
      {"shake_cycles", [](DynamicsOptions& o) { o.shake_cycles = -1; }},
      {"shake_angle", [](DynamicsOptions& o) { o.shake_angle = 2.0; }},
      {"shake_amplitude", [](DynamicsOptions& o) { o.shake_amplitude = -1; }},
      {"rest_time", [](DynamicsOptions& o) { o.rest_time = -0.01; }},
      {"rest_speed", [](DynamicsOptions& o) { o.rest_speed = 0; }},
      {"rest_spin", [](DynamicsOptions& o) { o.rest_spin = std::nan(""); }},
  };
  for (const auto& [name, set] : cases) {
    DynamicsOptions o;
    set(o);
    try {
      validate(o);
      ADD_FAILURE() << name << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(protocol_from_name("shake_it"), std::invalid_argument);
  EXPECT_EQ(protocol_from_name("six_axis"), DynamicsProtocol::SixAxis);
}

TEST(BulletWorld, ConcaveObjectIsAGImpactMeshAndRests) {
  // Two 40 mm cubes 20 mm apart (one closed, non-convex solid): a GImpact mesh, not a hull (which would
  // fill the gap), with both cubes' mass; it rests on a slab within 0.1 mm for 1 s.
  const TriangleMesh two = concatenate({box(20, 20, 20), transformed(box(20, 20, 20), at(60, 0, 0))});
  const PreparedBody body = solid(two);
  EXPECT_FALSE(body.convex);
  EXPECT_NEAR(body.mass, 1000.0 * 2 * 40 * 40 * 40 * 1e-9, 1e-12);
  BulletWorld w(1.0 / 500.0, 50);
  w.add_body(solid(box(100, 100, 5)), at(30, 0, -5.5), false, 0.5, 1, 2);
  const int obj = w.add_body(body, at(0, 0, 20.6), true, 1.0, 2, 1);
  const Eigen::Vector3d weight(0, 0, -body.mass * 9.81);
  for (int s = 0; s < 100; ++s) {
    w.apply_force(obj, weight);
    w.step();
  }
  const Eigen::Vector3d c0 = w.center_of_mass(obj);
  EXPECT_NEAR(c0.z(), 20.0, 1.5);  // resting on the slab (margins included), not sunk or launched
  for (int s = 0; s < 500; ++s) {
    w.apply_force(obj, weight);
    w.step();
  }
  EXPECT_LT((w.center_of_mass(obj) - c0).norm(), 0.1);
}

TEST(BulletWorld, KinematicPlateCarriesABoxUp) {
  // A 60 mm cube resting on a kinematic slab under gravity: the slab moved up 100 mm in 0.5 s carries the
  // cube up with it (it pushes with its speed), and set_pose refuses a body that is not kinematic.
  BulletWorld w(1.0 / 500.0, 50);
  w.set_gravity({0, 0, -9.81});
  const int plate = w.add_body(solid(box(100, 100, 5)), at(0, 0, -5.5), false, 0.5, 1, 2, true);
  const int obj = w.add_body(solid(box(30, 30, 30)), at(0, 0, 30.5), true, 1.0, 2, 1);
  for (int s = 0; s < 50; ++s) w.step();  // settle onto the slab
  const double z0 = w.center_of_mass(obj).z();
  for (int s = 1; s <= 250; ++s) {
    w.set_pose(plate, at(0, 0, -5.5 + 100.0 * s / 250.0));
    w.step();
  }
  EXPECT_NEAR(w.pose(plate).translation().z(), 94.5, 1e-9);
  EXPECT_NEAR(w.center_of_mass(obj).z() - z0, 100.0, 1.0);
  EXPECT_THROW(w.set_pose(obj, at(0, 0, 0)), std::invalid_argument);
}

TEST(DynamicValidator, LiftProfileRisesToTheHeightWithinTheSpeed) {
  DynamicsOptions o;  // 100 mm at 200 mm/s, 4,000 mm/s^2 ramps: 0.05 s up to speed, 0.45 s climbing, 0.05 s stopping
  EXPECT_NEAR(lift_duration(o), 0.55, 1e-12);
  double last = 0.0;
  for (double t = 0.001; t <= 0.6; t += 0.001) {
    const double z = lift_offset(o, t);
    EXPECT_GE(z, last);
    EXPECT_LE(z - last, 0.2 + 1e-9);  // <= 200 mm/s x 1 ms
    last = z;
  }
  EXPECT_DOUBLE_EQ(lift_offset(o, 0.55), 100.0);
  EXPECT_NEAR(lift_offset(o, 0.275), 50.0, 1e-9);  // symmetric
  o.lift_height = 4.0;                             // too short to reach the speed: a triangle, 2 sqrt(h / a)
  EXPECT_NEAR(lift_duration(o), 2.0 * std::sqrt(4.0 / 4000.0), 1e-12);
  EXPECT_NEAR(lift_offset(o, 0.5 * lift_duration(o)), 2.0, 1e-9);
}

TEST(DynamicValidator, SpherePowerGraspHeldWhenLifted) {
  const GraspResult g = sphere_power_grasp();
  ASSERT_EQ(g.status, GraspStatus::Ok);
  DynamicsOptions o;
  o.protocol = DynamicsProtocol::Lift;
  o.rest_time = 0.0;  // every phase its full time
  const DynamicsResult r = DynamicValidator(*sphere_tester(), o).validate(g);
  EXPECT_EQ(r.outcome, DynamicOutcome::Held) << outcome_name(r.outcome) << " in phase " << r.phase;
  EXPECT_EQ(r.phase, 2);
  EXPECT_LT(r.displacement, 20.0);
  // settle 150 steps, the climb 275, the hold 250: the whole protocol ran
  EXPECT_EQ(r.steps, 150 + 275 + 250);
  // Ending the settle and the hold at rest (the default): held too, the climb still in full, and each
  // of the two constant-load phases at least its 10 steps at rest after its first.
  o.rest_time = DynamicsOptions{}.rest_time;
  const DynamicsResult early = DynamicValidator(*sphere_tester(), o).validate(g);
  EXPECT_EQ(early.outcome, DynamicOutcome::Held) << outcome_name(early.outcome) << " in phase " << early.phase;
  EXPECT_LT(early.steps, r.steps);
  EXPECT_GE(early.steps, 275 + 2 * 11);
}

TEST(DynamicValidator, LiftWithNoContactIsNotHeld) {
  DynamicsOptions o;
  o.protocol = DynamicsProtocol::Lift;
  const DynamicValidator v(*sphere_tester(), o);
  Eigen::Isometry3d palm = Eigen::Isometry3d::Identity();
  palm.translation() << 400, 0, 0;
  const DynamicsResult r = v.validate(palm, Eigen::VectorXd::Zero(barrett()->num_joints()));
  EXPECT_FALSE(r.held());
  EXPECT_EQ(r.outcome, DynamicOutcome::LostContact);
  EXPECT_EQ(protocol_from_name("lift"), DynamicsProtocol::Lift);
  EXPECT_STREQ(protocol_name(DynamicsProtocol::Lift), "lift");
  o.lift_speed = 0;
  EXPECT_THROW(validate(o), std::invalid_argument);
}

TEST(DynamicValidator, TrajectoryRecordsTheSameRun) {
  // Recording changes nothing (the same bits), starts at the kinematic pose and ends at the final state.
  const GraspResult g = sphere_power_grasp();
  DynamicsOptions o;
  o.phase_time = 0.1;
  const DynamicValidator v(*sphere_tester(), o);
  const DynamicsResult plain = v.validate(g);
  std::vector<TrajectoryPoint> traj;
  const DynamicsResult r = v.validate(g.palm_pose, g.joints, 40, traj);
  EXPECT_EQ(r.outcome, plain.outcome);
  EXPECT_EQ(r.steps, plain.steps);
  EXPECT_EQ(std::memcmp(&r.displacement, &plain.displacement, sizeof(double)), 0);
  ASSERT_EQ(traj.size(), static_cast<size_t>(1 + r.steps / 40 + (r.steps % 40 ? 1 : 0)));
  EXPECT_EQ(traj.front().time, 0.0);
  EXPECT_LT((traj.front().object_in_palm.matrix() - g.palm_pose.inverse().matrix()).norm(), 1e-9);
  EXPECT_NEAR(traj.back().time, r.steps * o.time_step, 1e-12);
  EXPECT_EQ(traj.back().phase, r.phase);
  for (size_t i = 1; i < traj.size(); ++i) {
    EXPECT_GT(traj[i].time, traj[i - 1].time);
    EXPECT_GE(traj[i].phase, traj[i - 1].phase);
  }
  EXPECT_THROW(v.validate(g.palm_pose, g.joints, 0, traj), std::invalid_argument);
}

TEST(DynamicValidator, ShakeProfileStartsAndEndsAtRest) {
  DynamicsOptions o;  // 2 cycles at 3 Hz
  EXPECT_NEAR(shake_duration(o), 2.0 / 3.0, 1e-12);
  EXPECT_EQ(shake_profile(o, 0.0), 0.0);
  EXPECT_EQ(shake_profile(o, shake_duration(o)), 0.0);
  EXPECT_EQ(shake_profile(o, 5.0), 0.0);
  EXPECT_NEAR(shake_profile(o, 1.0 / 6.0), 1.0, 1e-12);  // the top of the first cycle, 1 / (2 f)
  EXPECT_NEAR(shake_profile(o, 1.0 / 3.0), 0.0, 1e-12);  // back down after one cycle
  // At rest at both ends: the speed there is O(h), not the sine's 2 pi f.
  const double h = 1e-5;
  EXPECT_LT(shake_profile(o, h) / h, 1e-2);
  EXPECT_LT(shake_profile(o, shake_duration(o) - h) / h, 1e-2);
  // The mean of sin^2 over whole cycles is 1/2.
  double sum = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) sum += shake_profile(o, (i + 0.5) * shake_duration(o) / n);
  EXPECT_NEAR(sum / n, 0.5, 1e-6);
}

TEST(DynamicValidator, SpherePowerGraspHeldWhenShaken) {
  const GraspResult g = sphere_power_grasp();
  ASSERT_EQ(g.status, GraspStatus::Ok);
  DynamicsOptions o;
  o.protocol = DynamicsProtocol::Shake;
  o.rest_time = 0.0;  // every phase its full time
  const DynamicValidator v(*sphere_tester(), o);
  const DynamicsResult r = v.validate(g);
  EXPECT_EQ(r.outcome, DynamicOutcome::Held) << outcome_name(r.outcome) << " in phase " << r.phase;
  EXPECT_EQ(r.phase, 4);
  EXPECT_LT(r.displacement, 20.0);
  // settle 150, climb 275, hold 250, then the shake and the twist, ceil((2/3 s) / 2 ms) = 334 steps each
  EXPECT_EQ(r.steps, 150 + 275 + 250 + 2 * 334);
  EXPECT_EQ(protocol_from_name("shake"), DynamicsProtocol::Shake);
  EXPECT_STREQ(protocol_name(DynamicsProtocol::Shake), "shake");
}

TEST(DynamicValidator, ShakeWithNoContactIsNotHeld) {
  DynamicsOptions o;
  o.protocol = DynamicsProtocol::Shake;
  const DynamicValidator v(*sphere_tester(), o);
  Eigen::Isometry3d palm = Eigen::Isometry3d::Identity();
  palm.translation() << 400, 0, 0;
  EXPECT_EQ(v.validate(palm, Eigen::VectorXd::Zero(barrett()->num_joints())).outcome, DynamicOutcome::LostContact);
}

TEST(BulletWorld, ABodyWithItsOwnGravityKeepsIt) {
  // The validator's links carry no weight (their drives do) while the object falls: a body given its own
  // gravity keeps it when the world's is set again; the other body falls g t^2 / 2.
  BulletWorld w(0.002, 50);
  const PreparedBody b = solid(box(10, 10, 10));
  const int falls = w.add_body(b, at(0, 0, 0), true, 0.5, 1, 0);
  const int floats = w.add_body(b, at(100, 0, 0), true, 0.5, 1, 0);
  w.set_gravity({0, 0, -9.81});
  w.set_body_gravity(floats, Eigen::Vector3d::Zero());
  w.set_gravity({0, 0, -9.81});
  for (int i = 0; i < 100; ++i) w.step();
  EXPECT_NEAR(w.center_of_mass(falls).z(), -0.5 * 9810.0 * 0.2 * 0.2, 2.0);  // mm; semi-implicit Euler is ~1 % off
  EXPECT_NEAR(w.center_of_mass(floats).z(), 0.0, 1e-9);
}

TEST(DynamicValidator, HeavyLinksStillHoldALift) {
  // Links 4 x the sphere's 3 kg (12 kg each, their weight carried by the drives) still hold the lift.
  const GraspResult g = sphere_power_grasp();
  ASSERT_EQ(g.status, GraspStatus::Ok);
  DynamicsOptions o;
  o.protocol = DynamicsProtocol::Lift;
  o.link_mass_ratio = 4.0;
  const DynamicsResult r = DynamicValidator(*sphere_tester(), o).validate(g);
  EXPECT_EQ(r.outcome, DynamicOutcome::Held) << outcome_name(r.outcome) << " in phase " << r.phase;
  EXPECT_LT(r.displacement, 20.0);
}

TEST(BulletWorld, HullClimbFindsTheFarthestVertexLikeAFullScan) {
  // The support that Bullet's GJK and EPA call: climbing the hull's edge graph from any start vertex
  // must reach the farthest point along the direction, the same value a scan of every input point gives
  // (boxy, round and pinched superquadrics, a box whose face centres are not hull vertices, and a cloud).
  std::vector<Vertices> clouds;
  for (const auto& [e1, e2] : std::vector<std::pair<double, double>>{{0.1, 0.1}, {1.0, 1.0}, {1.9, 0.3}, {0.5, 1.6}})
    clouds.push_back(Superquadric(e1, e2, Eigen::Vector3d(1.0, 0.6, 0.3)).mesh(20).vertices);
  Vertices box_and_faces(14, 3);
  for (int i = 0; i < 8; ++i) box_and_faces.row(i) << (i & 1 ? 10 : -10), (i & 2 ? 20 : -20), (i & 4 ? 5 : -5);
  box_and_faces.bottomRows(6) << 10, 0, 0, -10, 0, 0, 0, 20, 0, 0, -20, 0, 0, 0, 5, 0, 0, -5;
  clouds.push_back(box_and_faces);
  std::srand(7);
  clouds.push_back(Vertices::Random(300, 3) * 50.0);
  for (size_t c = 0; c < clouds.size(); ++c) {
    const Vertices& points = clouds[c];
    const PreparedBody::Hull hull = detail::convex_hull_graph(points);
    ASSERT_GE(hull.vertices.rows(), 4) << "cloud " << c;
    ASSERT_EQ(hull.offsets.size(), static_cast<size_t>(hull.vertices.rows()) + 1) << "cloud " << c;
    if (c == 4) {  // the box: its 8 corners, 3 edges each; the face centres are not vertices
      EXPECT_EQ(hull.vertices.rows(), 8);
      for (int i = 0; i < 8; ++i) EXPECT_EQ(hull.offsets[i + 1] - hull.offsets[i], 3);
    }
    const double scale = points.cwiseAbs().maxCoeff();
    int start = 0;
    for (int k = 0; k < 2000; ++k) {
      const Eigen::Vector3d d = Eigen::Vector3d::Random().normalized();
      const double scan = (points * d).maxCoeff();
      // From the last answer and from a fresh start half the time.
      start = detail::climb_support(hull, d, k % 2 ? start : k % static_cast<int>(hull.vertices.rows()));
      ASSERT_NEAR(hull.vertices.row(start).dot(d.transpose()), scan, 1e-12 * scale)
          << "cloud " << c << " direction " << k;
      // From the cube map's start (how the shape calls it), also for directions along the axes and cell edges.
      const Eigen::Vector3d edge = k % 3 ? d : Eigen::Vector3d(d.array().round());
      const double edge_scan = (points * edge).maxCoeff();
      if (edge.squaredNorm() > 0)
        ASSERT_NEAR(hull.vertices.row(detail::hull_support(hull, edge)).dot(edge.transpose()), edge_scan, 1e-12 * scale)
            << "cloud " << c << " direction " << k;
    }
  }
}
