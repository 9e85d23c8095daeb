// HandModel::build (hand_builder.hpp), the one builder every hand reader feeds: descriptions written
// here in C++ from graspit-facts.md §1 and from tests/cpp/data/two_finger.json, without the JSON
// reader, must give the very models the reader gives (field for field, pose for pose, bit for bit);
// non-convex, open or inside-out parts are refused naming the link and the part; bad descriptions are
// refused naming the field.
#include <gtest/gtest.h>

#include "sqgrasp/hand.hpp"

#include "hand_file_text.hpp"
#include "sqgrasp/hand_builder.hpp"
#include "sqgrasp/primitives.hpp"

#include "test_hand_same.hpp"

#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

using namespace sqgrasp;
using sqgrasp_test::expect_same_hand;
using sqgrasp_test::read;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

// A regular `segments`-gon prism along `axis`, optionally clipped in its (u, v) plane: the hand
// file's "cylinder" part.
TriangleMesh cylinder(int axis, Eigen::Vector2d center, double radius, int segments, double lo, double hi,
                      double vmin = -kInf, double vmax = kInf) {
  return prism_mesh(axis, clip_polygon(regular_polygon(center, radius, segments), -kInf, kInf, vmin, vmax), lo, hi);
}

Eigen::Isometry3d translate(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translate(Eigen::Vector3d(x, y, z));
  return t;
}

Eigen::Isometry3d rotate(Eigen::Isometry3d t, double deg, const Eigen::Vector3d& axis) {
  t.rotate(Eigen::AngleAxisd(deg * kDeg, axis));
  return t;
}

JointDescription joint(const char* dof, double ratio, double theta_deg, double a, double alpha_deg, double min_deg,
                       double max_deg, LinkDescription link) {
  JointDescription j;
  j.dof = dof;
  j.ratio = ratio;
  j.theta_offset = theta_deg * kDeg;
  j.d = 0.0;
  j.a = a;
  j.alpha = alpha_deg * kDeg;
  j.min = min_deg * kDeg;
  j.max = max_deg * kDeg;
  j.link = std::move(link);
  return j;
}

DofDescription dof(const char* name, DofType type, double min_deg, double max_deg, double close_velocity) {
  DofDescription d;
  d.name = name;
  d.type = type;
  d.min = min_deg * kDeg;
  d.max = max_deg * kDeg;
  d.close_velocity = close_velocity;
  return d;
}

// The Barrett BH-262 of graspit-facts.md §1 (DH table §1.3, bases §1.1, limits §1.2, self-collision
// §1.8) with the convex geometry barrett.json describes, written out without the reader.
HandDescription barrett_description() {
  HandDescription h;
  h.name = "barrett";
  h.approach_point = Eigen::Vector3d(0, 0, 0);
  h.approach_direction = Eigen::Vector3d(0, 0, 1);
  h.dofs = {dof("spread", DofType::Rigid, 0, 180, 0), dof("finger1", DofType::Breakaway, 0, 144, 1),
            dof("finger2", DofType::Breakaway, 0, 144, 1), dof("thumb", DofType::Breakaway, 0, 144, 1)};
  const std::vector<TriangleMesh> knuckle = {box_mesh({-61.9, -33.5, -12.4}, {-10.0, 0.0, 12.4}),
                                             cylinder(2, {0.6, 0}, 13.8, 24, -12.4, 12.4),
                                             box_mesh({-10.0, -33.5, -12.4}, {14.4, 0.0, 12.4})};
  const std::vector<TriangleMesh> proximal = {prism_mesh(2,
                                                         {{-84.0, -6.0},
                                                          {-78.0, -11.75},
                                                          {2.0, -11.75},
                                                          {7.7, -6.0},
                                                          {7.7, 8.0},
                                                          {-13.66, 13.0},
                                                          {-55.26, 15.0},
                                                          {-84.0, 9.0}},
                                                         -9.45, 9.45)};
  const std::vector<TriangleMesh> distal = {prism_mesh(2,
                                                       {{-65.5, -9.1},
                                                        {-2, -9.1},
                                                        {-0.965, -8.964},
                                                        {0, -8.564},
                                                        {0.828, -7.928},
                                                        {1.464, -7.1},
                                                        {1.864, -6.135},
                                                        {2, -5.1},
                                                        {2, 6.73},
                                                        {1.864, 7.765},
                                                        {1.464, 8.73},
                                                        {0.828, 9.558},
                                                        {0, 10.194},
                                                        {-0.965, 10.594},
                                                        {-2, 10.73},
                                                        {-65.5, 10.73}},
                                                       -11.5, 11.5)};
  h.palm = {"palm",
            Material::Plastic,
            {cylinder(2, {0, 0}, 44.5, 32, -82.9, -34.5), cylinder(2, {0, 0}, 44.5, 32, -34.5, 0.0, -26.5, 26.5),
             cylinder(0, {-50.6, -1.0}, 13.8, 24, -12.4, 12.4), box_mesh({-12.4, -64.4, -34.5}, {12.4, -36.8, -1.0})}};
  auto link = [](const std::string& name, Material m, const std::vector<TriangleMesh>& parts) {
    return LinkDescription{name, m, parts};
  };
  for (int f = 1; f <= 2; ++f) {
    const std::string n = "finger" + std::to_string(f);
    ChainDescription c;
    c.name = n;
    c.base = f == 1 ? rotate(translate(25, 0, -1), 180, Eigen::Vector3d::UnitY()) : translate(-25, 0, -1);
    c.joints = {joint("spread", 1, 90, 50, f == 1 ? -90 : 90, 0, 180, link(n + "_knuckle", Material::Plastic, knuckle)),
                joint(n.c_str(), 1, 5, 70, 0, 0, 144, link(n + "_proximal", Material::Plastic, proximal)),
                joint(n.c_str(), 0.333333333, 40, 55, 0, 0, 144, link(n + "_distal", Material::Rubber, distal))};
    h.chains.push_back(c);
  }
  ChainDescription thumb;
  thumb.name = "thumb";
  thumb.base = rotate(rotate(translate(0, -50, -1), -90, Eigen::Vector3d::UnitY()), -90, Eigen::Vector3d::UnitZ());
  thumb.joints = {joint("thumb", 1, 5, 70, 0, 0, 144, link("thumb_proximal", Material::Plastic, proximal)),
                  joint("thumb", 0.333333333, 40, 55, 0, 0, 144, link("thumb_distal", Material::Rubber, distal))};
  h.chains.push_back(thumb);
  h.self_collision.rule = SelfCollisionRule::GraspIt;
  return h;
}

// tests/cpp/data/two_finger.json written out.
HandDescription two_finger_description() {
  HandDescription h;
  h.name = "two_finger";
  h.approach_point = Eigen::Vector3d(0, 0, 5);
  h.approach_direction = Eigen::Vector3d(0, 0, 2);  // the builder normalises it
  h.dofs = {dof("grip", DofType::Breakaway, 0, 90, 1), dof("tip", DofType::Rigid, 0, 120, 0.5)};
  h.palm = {"palm", Material::Metal, {cylinder(2, {0, 0}, 30, 16, -40, 0)}};
  const TriangleMesh proximal = box_mesh({-40, -5, -8}, {0, 5, 8});
  const TriangleMesh distal = prism_mesh(2, {{-30, -5}, {0, -5}, {4, 0}, {0, 5}, {-30, 5}}, -8, 8);
  for (int side = 0; side < 2; ++side) {
    const std::string n = side == 0 ? "left" : "right";
    const double s = side == 0 ? -1.0 : 1.0;
    ChainDescription c;
    c.name = n;
    c.base = rotate(translate(20 * s, 0, 0), 90, Eigen::Vector3d(1, 0, 0));
    c.joints = {joint("grip", s, 90, 40, 0, side == 0 ? -90 : 0, side == 0 ? 0 : 90,
                      {n + "_proximal", Material::Wood, {proximal}}),
                joint("tip", 0.5 * s, 0, 30, 0, side == 0 ? -45 : 0, side == 0 ? 0 : 45,
                      {n + "_distal", Material::Rubber, {distal}})};
    h.chains.push_back(c);
  }
  h.self_collision.rule = SelfCollisionRule::All;
  h.self_collision.disable = {{"palm", "left_proximal"},
                              {"palm", "right_proximal"},
                              {"left_proximal", "left_distal"},
                              {"right_proximal", "right_distal"}};
  return h;
}

std::string build_error(const HandDescription& d) {
  try {
    HandModel::build(d);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

// An L-shaped prism (two boxes' union): closed and outward, but not convex.
TriangleMesh l_prism() {
  const Eigen::Vector2d p[6] = {{-30, -5}, {0, -5}, {0, 0}, {-15, 0}, {-15, 5}, {-30, 5}};
  TriangleMesh m;
  m.vertices.resize(12, 3);
  for (int i = 0; i < 6; ++i) {
    m.vertices.row(i) << p[i].x(), p[i].y(), -8;
    m.vertices.row(i + 6) << p[i].x(), p[i].y(), 8;
  }
  m.faces.resize(2 * 4 + 2 * 6, 3);
  int f = 0;
  // Caps fanned from the reflex corner 3, which sees the whole L.
  for (int k : {4, 5, 0, 1}) {
    m.faces.row(f++) << 6 + 3, 6 + k, 6 + (k + 1) % 6;
    m.faces.row(f++) << 3, (k + 1) % 6, k;
  }
  for (int i = 0; i < 6; ++i) {
    const int j = (i + 1) % 6;
    m.faces.row(f++) << i, j, 6 + j;
    m.faces.row(f++) << i, 6 + j, 6 + i;
  }
  return m;
}
}  // namespace

TEST(HandBuilder, BarrettFromADescriptionIsTheShippedModel) {
  const HandModel built = HandModel::build(barrett_description());
  const HandModel shipped = HandModel::barrett();
  expect_same_hand(built, shipped);
  // And from the JSON reader's own description of the shipped file.
  const HandDescription read_back =
      hand_description_from_json_text(read(std::string(SQGRASP_HANDS_DIR) + "/barrett.json"), "barrett.json");
  EXPECT_EQ(read_back.source, "barrett.json");
  const HandModel from_read = HandModel::build(read_back);
  EXPECT_EQ(from_read.source(), "barrett.json");
  expect_same_hand(from_read, shipped);
}

TEST(HandBuilder, TwoFingerFromADescriptionIsTheFileModel) {
  const std::string path = std::string(SQGRASP_TEST_DATA_DIR) + "/two_finger.json";
  const HandModel file = HandModel::load(path);
  const HandModel built = HandModel::build(two_finger_description());
  expect_same_hand(built, file);
  EXPECT_TRUE(built.approach_direction() == Eigen::Vector3d(0, 0, 1));
  EXPECT_EQ(built.self_collision_pairs().size(), 6u);
}

TEST(HandBuilder, TheL_ShapedPartIsNamedAndRefused) {
  const TriangleMesh l = l_prism();
  ASSERT_TRUE(check_mesh(l).ok()) << check_mesh(l).problem();  // a good solid, only not convex
  HandDescription d = two_finger_description();
  d.chains[0].joints[1].link.parts.push_back(l);
  const std::string e = build_error(d);
  EXPECT_NE(e.find("chains[0].joints[1].link.parts[1] (link \"left_distal\", part 1): not convex"), std::string::npos)
      << e;
  d = two_finger_description();
  d.palm.parts = {l};
  EXPECT_NE(build_error(d).find("palm.parts[0] (link \"palm\", part 0): not convex"), std::string::npos)
      << build_error(d);
  EXPECT_THROW(check_convex_part(l, "l"), std::invalid_argument);
}

TEST(HandBuilder, OpenInsideOutAndLooseVertexPartsAreRefused) {
  const TriangleMesh box = box_mesh({-40, -5, -8}, {0, 5, 8});
  EXPECT_NO_THROW(check_convex_part(box, "box"));
  // A finely divided round part is still its own hull (the tolerance scales with the part).
  EXPECT_NO_THROW(check_convex_part(cylinder(1, {100, -300}, 250, 1024, -1000, 1000), "cylinder"));
  auto error = [](const TriangleMesh& m) {
    try {
      check_convex_part(m, "chains[1].joints[0].link.parts[0] (link \"right_proximal\", part 0)");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  TriangleMesh open = box;
  open.faces.conservativeResize(open.faces.rows() - 1, 3);
  EXPECT_NE(error(open).find("right_proximal\", part 0): expected a closed, outward mesh"), std::string::npos)
      << error(open);
  TriangleMesh inside_out = box;
  inside_out.faces.col(1).swap(inside_out.faces.col(2));
  EXPECT_NE(error(inside_out).find("expected a closed, outward mesh"), std::string::npos) << error(inside_out);
  TriangleMesh loose = box;  // a vertex on no face, outside the box: GJK would take it into the hull
  loose.vertices.conservativeResize(loose.vertices.rows() + 1, 3);
  loose.vertices.row(loose.vertices.rows() - 1) << 10, 0, 0;
  EXPECT_NE(error(loose).find("vertex 8 lies 10 mm outside"), std::string::npos) << error(loose);
  loose.vertices.row(loose.vertices.rows() - 1) << -20, 0, 0;  // inside: still not the hull's vertex set
  EXPECT_NE(error(loose).find("vertex 8 is on no face"), std::string::npos) << error(loose);
  // A dent of 1e-6 of the part's size is found; a wobble of 1e-12 is not.
  for (double dent : {1e-6, 1e-12}) {
    TriangleMesh m = cylinder(2, {0, 0}, 30, 16, -40, 0);
    m.vertices(0, 0) -= dent * 80;  // pushed inward along x: a slightly non-convex rim
    EXPECT_EQ(error(m).find("not convex") != std::string::npos, dent > 1e-9) << dent << ": " << error(m);
  }
}

TEST(HandBuilder, BadDescriptionsNameTheField) {
  struct Case {
    std::function<void(HandDescription&)> change;
    std::string expect;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Case cases[] = {
      {[](HandDescription& d) { d.dofs[1].name = "grip"; }, "dofs[1].name: DOF name \"grip\" is used twice"},
      {[](HandDescription& d) { d.dofs[0].name = ""; }, "dofs[0].name: expected a non-empty name"},
      {[](HandDescription& d) { d.chains[1].joints[1].link.name = "left_distal"; },
       "chains[1].joints[1].link.name: link name \"left_distal\" is used twice"},
      {[](HandDescription& d) { d.chains[0].joints[0].link.name = "palm"; },
       "chains[0].joints[0].link.name: link name \"palm\" is used twice"},
      {[](HandDescription& d) { d.chains[1].name = "left"; }, "chains[1].name: chain name \"left\" is used twice"},
      {[](HandDescription& d) { d.chains[1].joints[0].dof = "grap"; },
       "chains[1].joints[0].dof: DOF \"grap\" is not in dofs: allowed \"grip\", \"tip\""},
      {[](HandDescription& d) { d.dofs.push_back(dof("wrist", DofType::Rigid, 0, 1, 0)); },
       "dofs[2]: DOF \"wrist\" is driven by no joint"},
      {[](HandDescription& d) { std::swap(d.dofs[1].min, d.dofs[1].max); }, "dofs[1]: min = 2.0944 > max = 0 rad"},
      {[](HandDescription& d) { d.chains[1].joints[1].min = 1.0; },
       "chains[1].joints[1]: min = 1 > max = 0.785398 rad"},
      {[nan](HandDescription& d) { d.chains[0].joints[0].max = nan; },
       "chains[0].joints[0].max: expected a finite number"},
      {[](HandDescription& d) { d.dofs[1].min = 100 * kDeg; }, "dofs[1]: DOF \"tip\" has no range left"},
      {[](HandDescription& d) { d.chains[0].joints[0].ratio = 0; },
       "chains[0].joints[0].ratio: expected a non-zero coupling ratio"},
      {[nan](HandDescription& d) { d.chains[0].joints[1].a = nan; }, "chains[0].joints[1].a: expected a finite number"},
      {[](HandDescription& d) { d.dofs.clear(); }, "dofs: expected at least one DOF"},
      {[](HandDescription& d) { d.chains.clear(); }, "chains: expected at least one chain"},
      {[](HandDescription& d) { d.chains[1].joints.clear(); }, "chains[1].joints: expected at least one joint"},
      {[](HandDescription& d) { d.palm.parts.clear(); }, "palm.parts: expected at least one part"},
      {[](HandDescription& d) { d.chains[0].joints[1].link.material = static_cast<Material>(kNumMaterials); },
       "chains[0].joints[1].link.material: material 7 is not a Material"},
      {[](HandDescription& d) { d.approach_direction.setZero(); }, "approach.direction: expected a non-zero direction"},
      {[](HandDescription& d) { d.chains[0].base.linear() *= 2.0; }, "chains[0].base: expected a rigid transform"},
      {[](HandDescription& d) {
         d.self_collision.enable = {{"palm", "left_thumb"}};
       },
       "self_collision.enable[0][1]: link \"left_thumb\" is not a link of this hand"},
      {[](HandDescription& d) {
         d.self_collision.enable = {{"palm", "palm"}};
       },
       "self_collision.enable[0]: expected two different links"},
      {[](HandDescription& d) {
         d.self_collision.enable = {{"left_proximal", "palm"}};
       },
       "self_collision.enable[0]: pair [\"left_proximal\", \"palm\"] is listed twice"},
  };
  ASSERT_EQ(build_error(two_finger_description()), "(no error)");
  for (const Case& c : cases) {
    HandDescription d = two_finger_description();
    c.change(d);
    const std::string e = build_error(d);
    EXPECT_NE(e.find(c.expect), std::string::npos) << "want \"" << c.expect << "\"\n got \"" << e << "\"";
  }
}

TEST(HandBuilder, JsonErrorsFromTheBuilderNameTheFile) {
  const std::string ok = read(std::string(SQGRASP_TEST_DATA_DIR) + "/two_finger.json");
  std::string bad = ok;
  const std::string from = "{\"dof\": \"grip\", \"theta_offset_deg\": 90";
  ASSERT_NE(bad.find(from), std::string::npos);
  bad.replace(bad.find(from), from.size(), "{\"dof\": \"grap\", \"theta_offset_deg\": 90");
  // The reader accepts it (a DOF name is a string); the builder names the field and the file.
  EXPECT_NO_THROW(hand_description_from_json_text(bad, "two.json"));
  try {
    HandModel::from_json_text(bad, "two.json");
    ADD_FAILURE() << "accepted a joint driven by an unknown DOF";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("chains[1].joints[0].dof: DOF \"grap\" is not in dofs"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("(in two.json)"), std::string::npos) << e.what();
  }
}
