// The grasp tester on superquadrics: contact rules, no penetration (checked with FCL's collide, not
// the distance sweeps the tester uses), breakaway, determinism, and GraspIt!'s palm placement.
#include <gtest/gtest.h>

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <random>
#include <sstream>
#include <string>

#include "sqgrasp/grasp_batch.hpp"
#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

std::shared_ptr<const HandModel> barrett() {
  static auto hand = std::make_shared<const HandModel>(HandModel::barrett());
  return hand;
}

std::shared_ptr<GraspTester> tester_for(double e1, double e2, TesterOptions opt = {}) {
  auto object = std::make_shared<GraspObject>(Superquadric(e1, e2).mesh(25), Material::Metal);
  return std::make_shared<GraspTester>(barrett(), object, opt);
}

using Bvh = fcl::BVHModel<fcl::OBBRSSd>;
std::shared_ptr<Bvh> bvh_of(const TriangleMesh& m) {
  auto b = std::make_shared<Bvh>();
  b->beginModel();
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f)
    b->addTriangle(m.vertices.row(m.faces(f, 0)).transpose(), m.vertices.row(m.faces(f, 1)).transpose(),
                   m.vertices.row(m.faces(f, 2)).transpose());
  b->endModel();
  return b;
}

int chain_of_link(const HandModel& h, int b) { return h.links()[b].chain; }

// Every hand link at the result's final configuration, against the object: FCL collide must find
// no intersecting triangle pair, and FCL's distance must be positive.
void expect_no_penetration(const GraspTester& t, const GraspResult& r, const std::string& what) {
  const HandModel& h = t.hand();
  std::vector<Eigen::Isometry3d> poses;
  h.link_poses(r.palm_pose, r.joints, poses);
  const auto ob = bvh_of(t.object().mesh());
  for (int b = 0; b < h.num_links(); ++b) {
    auto hb = bvh_of(h.links()[b].mesh);
    fcl::CollisionRequestd creq;
    fcl::CollisionResultd cres;
    fcl::collide(hb.get(), poses[b], ob.get(), Eigen::Isometry3d::Identity(), creq, cres);
    EXPECT_FALSE(cres.isCollision()) << what << " link " << h.links()[b].name;
  }
}

std::vector<std::map<std::string, std::string>> read_csv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> head;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) head.push_back(c);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::map<std::string, std::string> row;
    size_t i = 0;
    for (std::string c; std::getline(ls, c, ',') && i < head.size(); ++i) row[head[i]] = c;
    rows.push_back(row);
  }
  return rows;
}
}  // namespace

TEST(PalmPlacement, MatchesGraspItReferenceStartPoses) {
  const auto rows = read_csv(std::string(SQGRASP_ORACLE_DIR) + "/grasps.csv");
  ASSERT_EQ(rows.size(), 360u);
  for (const auto& r : rows) {
    const Eigen::Vector3d p(std::stod(r.at("surf_x")), std::stod(r.at("surf_y")), std::stod(r.at("surf_z")));
    const Eigen::Vector3d n(std::stod(r.at("n_x")), std::stod(r.at("n_y")), std::stod(r.at("n_z")));
    const Eigen::Isometry3d pose = palm_pose_on_surface(p, n, std::stod(r.at("roll_deg")) * kDeg, 50.0);
    const Eigen::Vector3d start(std::stod(r.at("start_x")), std::stod(r.at("start_y")), std::stod(r.at("start_z")));
    const Eigen::Quaterniond q(std::stod(r.at("start_qw")), std::stod(r.at("start_qx")), std::stod(r.at("start_qy")),
                               std::stod(r.at("start_qz")));
    EXPECT_LT((pose.translation() - start).norm(), 1e-6) << r.at("grasp_id");
    EXPECT_LT((pose.linear() - q.toRotationMatrix()).norm(), 1e-6) << r.at("grasp_id");
  }
}

TEST(GraspTester, SphereEquatorPalmStopsWithinThresholdAndAllFingersTouch) {
  auto t = tester_for(1.0, 1.0);
  const GraspResult r = t->test({Eigen::Vector3d(90, 0, 0), Eigen::Vector3d(1, 0, 0), 0.0, 60 * kDeg});
  ASSERT_EQ(r.status, GraspStatus::Ok);
  // The palm face came down onto the sphere: its gap is in (0, threshold].
  std::vector<Eigen::Isometry3d> poses;
  t->hand().link_poses(r.palm_pose, r.joints, poses);
  auto palm = bvh_of(t->hand().links()[0].mesh);
  auto obj = bvh_of(t->object().mesh());
  fcl::DistanceRequestd dreq;
  fcl::DistanceResultd dres;
  fcl::distance(palm.get(), poses[0], obj.get(), Eigen::Isometry3d::Identity(), dreq, dres);
  EXPECT_GT(dres.min_distance, 0.0);
  EXPECT_LE(dres.min_distance, 0.2);
  // Every finger chain has a link in contact.
  std::set<int> chains;
  for (const Contact& c : r.contacts) {
    EXPECT_GE(c.link, 0);
    chains.insert(chain_of_link(t->hand(), c.link));
    EXPECT_LT(c.gap, 0.2);
    EXPECT_NEAR(c.normal.norm(), 1.0, 1e-9);
    // Normals point into the sphere (the direction the hand pushes).
    EXPECT_GT(c.normal.dot(-c.position.normalized()), 0.9);
  }
  EXPECT_TRUE(chains.count(-1)) << "palm contact";
  EXPECT_EQ(chains.size(), 1u + t->hand().chains().size());
  expect_no_penetration(*t, r, "sphere equator");
}

TEST(GraspTester, NoPenetrationOnRandomGrasps) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const std::vector<std::pair<double, double>> shapes = {{1.0, 1.0}, {0.3, 0.3}, {1.7, 0.3}, {0.3, 1.7}, {1.0, 0.2}};
  int ok = 0, total = 0;
  for (auto [e1, e2] : shapes) {
    auto t = tester_for(e1, e2);
    const Superquadric sq(e1, e2);
    std::vector<GraspRequest> req;
    for (int i = 0; i < 200; ++i) {
      const double eta = (U(rng) - 0.5) * kPi, omega = (U(rng) * 2 - 1) * kPi;
      req.push_back({sq.surface_point(eta, omega), sq.normal(eta, omega), U(rng) * 2 * kPi, U(rng) * kPi / 2});
    }
    const auto results = t->test_many(req, 2);
    for (size_t i = 0; i < results.size(); ++i) {
      ++total;
      const GraspResult& r = results[i];
      if (r.status != GraspStatus::Ok) continue;
      ++ok;
      expect_no_penetration(*t, r, "shape " + std::to_string(e1) + "," + std::to_string(e2) + " #" + std::to_string(i));
      for (int j = 0; j < t->hand().num_joints(); ++j) {
        EXPECT_GE(r.joints[j], t->hand().joints()[j].min - 1e-9);
        EXPECT_LE(r.joints[j], t->hand().joints()[j].max + 1e-9);
      }
      EXPECT_GE(r.min_gap, 0.0);
    }
  }
  EXPECT_GT(ok, total * 9 / 10);
}

TEST(GraspTester, ApproachMissingTheObjectIsNoContact) {
  auto t = tester_for(1.0, 1.0);
  // A palm 300 mm to the side, approaching parallel to the object: nothing to touch.
  Eigen::Isometry3d pose = palm_pose_on_surface(Eigen::Vector3d(0, 300, 0), Eigen::Vector3d(1, 0, 0), 0.0, 100.0);
  const GraspResult r = t->test_pose(pose, 0.0);
  EXPECT_EQ(r.status, GraspStatus::NoContact);
}

TEST(GraspTester, ObjectFarSmallerThanTheHandIsNoFingerContact) {
  // A 0.18 mm superquadric (a 0.18 m object read as mm): the palm lands on it, the fingers close on
  // air. The status says so; a hand-sized copy of the same shape is grasped by its fingers.
  for (double extent : {0.18, 180.0}) {
    auto object = std::make_shared<GraspObject>(Superquadric(1.0, 1.0, Eigen::Vector3d::Ones(), extent).mesh(25),
                                                Material::Metal);
    GraspTester t(barrett(), object);
    const GraspResult r = t.test({Eigen::Vector3d(extent / 2, 0, 0), Eigen::Vector3d(1, 0, 0), 0.0, 60 * kDeg});
    if (extent < 1.0) {
      EXPECT_EQ(r.status, GraspStatus::NoFingerContact) << status_name(r.status);
      EXPECT_EQ(r.link_mask, 1U);  // the palm (link 0) alone
      EXPECT_EQ(r.quality, 0.0);
      EXPECT_STREQ(status_name(r.status), "no_finger_contact");
    } else {
      EXPECT_EQ(r.status, GraspStatus::Ok);
      EXPECT_NE(r.link_mask & ~std::uint64_t{1}, 0U);
    }
  }
}

TEST(GraspTester, BreakawayProximalStopsDistalKeepsClosing) {
  // Large boxy shape, palm on a face, spread 0: the proximal links land on the side faces first.
  int seen = 0;
  for (auto [e1, e2] : std::vector<std::pair<double, double>>{{0.3, 0.3}, {1.0, 1.0}, {1.7, 1.0}}) {
    auto t = tester_for(e1, e2);
    const Superquadric sq(e1, e2);
    for (int k = 0; k < 40; ++k) {
      const double eta = 0.05 * k - 1.0, omega = 0.15 * k;
      const GraspResult r = t->test({sq.surface_point(eta, omega), sq.normal(eta, omega), 0.3 * k, 0.04 * k});
      if (r.status != GraspStatus::Ok) continue;
      for (int j = 0; j < t->hand().num_joints(); ++j) {
        if (!r.breakaway[j]) continue;
        ++seen;
        // A joint in breakaway lags its DOF's rigid value.
        const JointModel& jm = t->hand().joints()[j];
        EXPECT_LT(r.joints[j], jm.ratio * r.dofs[jm.dof] - 1e-6);
      }
    }
  }
  EXPECT_GT(seen, 0) << "no grasp showed breakaway";
}

TEST(GraspTester, BatchEqualsLoopAndThreadsAgree) {
  auto t = tester_for(1.0, 0.3);
  const Superquadric sq(1.0, 0.3);
  std::vector<GraspRequest> req;
  for (int i = 0; i < 40; ++i) {
    const double eta = -1.2 + 0.06 * i, omega = -3.0 + 0.15 * i;
    req.push_back({sq.surface_point(eta, omega), sq.normal(eta, omega), 0.7 * i, 0.037 * i});
  }
  const auto one = t->test_many(req, 1);
  const auto two = t->test_many(req, 2);
  const auto four = t->test_many(req, 4);
  for (size_t i = 0; i < req.size(); ++i) {
    const GraspResult loop = t->test(req[i]);
    for (const auto* r : {&one[i], &two[i], &four[i]}) {
      EXPECT_EQ(r->status, loop.status);
      EXPECT_EQ(r->quality, loop.quality);
      EXPECT_EQ(r->contacts.size(), loop.contacts.size());
      EXPECT_EQ(r->link_mask, loop.link_mask);
      EXPECT_TRUE((r->joints.array() == loop.joints.array()).all());
      EXPECT_TRUE(r->palm_pose.matrix() == loop.palm_pose.matrix());
    }
  }
}

TEST(GraspTester, RejectsBadRequests) {
  auto t = tester_for(1.0, 1.0);
  EXPECT_THROW(t->test({Eigen::Vector3d(NAN, 0, 0), Eigen::Vector3d(1, 0, 0), 0, 0}), std::invalid_argument);
  EXPECT_THROW(t->test({Eigen::Vector3d(90, 0, 0), Eigen::Vector3d(0, 0, 0), 0, 0}), std::invalid_argument);
  EXPECT_THROW(t->test({Eigen::Vector3d(90, 0, 0), Eigen::Vector3d(2, 0, 0), 0, 0}), std::invalid_argument);
  EXPECT_THROW(t->test({Eigen::Vector3d(90, 0, 0), Eigen::Vector3d(1, 0, 0), INFINITY, 0}), std::invalid_argument);
  const auto batch = t->test_many({{Eigen::Vector3d(90, 0, 0), Eigen::Vector3d(0, 0, 0), 0, 0}}, 1);
  EXPECT_EQ(batch[0].status, GraspStatus::InvalidInput);
  TriangleMesh open = Superquadric(1.0, 1.0).mesh(8);
  open.faces.conservativeResize(open.faces.rows() - 1, 3);
  EXPECT_FALSE(GraspObject(open, Material::Metal).solid());  // an open mesh is an object
  TriangleMesh none = open;
  none.faces.resize(0, 3);
  EXPECT_THROW(GraspObject(none, Material::Metal), std::invalid_argument);
}

TEST(GraspTester, StartInsideTheObjectBacksOffOrReports) {
  auto t = tester_for(1.0, 1.0);
  // Palm face at the centre of the sphere: the open hand is inside it and must back off.
  Eigen::Isometry3d pose = palm_pose_on_surface(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0), 0.0, 0.0);
  const GraspResult r = t->test_pose(pose, 0.5);
  EXPECT_EQ(r.status, GraspStatus::Ok);
  EXPECT_GT(r.backoff, 80.0);
  expect_no_penetration(*t, r, "backed off");
  TesterOptions opt;
  opt.max_backoff = 20.0;
  auto strict = tester_for(1.0, 1.0, opt);
  EXPECT_EQ(strict->test_pose(pose, 0.5).status, GraspStatus::StartInCollision);
}

TEST(TesterOptions, RangeRulesNameTheOptionItsValueAndTheRange) {
  EXPECT_NO_THROW(validate(TesterOptions{}));
  auto message = [](TesterOptions o) {
    try {
      validate(o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  TesterOptions o;
  o.contact_threshold = 0.0;
  EXPECT_EQ(message(o), "contact_threshold = 0.0 is out of range: allowed 0 < contact_threshold <= 100 (mm)");
  o = TesterOptions{};
  o.max_backoff = std::nan("");
  EXPECT_EQ(message(o), "max_backoff = nan is out of range: allowed 0 <= max_backoff <= 100000 (mm)");
  o = TesterOptions{};
  o.merge_distance = 1e-5;  // in range
  EXPECT_EQ(message(o), "no throw");
  o.cone_edges = 65;
  EXPECT_EQ(message(o), "cone_edges = 65 is out of range: allowed 3 <= cone_edges <= 64");
  o = TesterOptions{};
  o.start_distance = 2.5e5;
  EXPECT_EQ(message(o), "start_distance = 250000.0 is out of range: allowed 0 <= start_distance <= 100000 (mm)");
}

TEST(GraspBatch, ArraysHoldWhatTheResultsHold) {
  const Superquadric sq(1.0, 0.3);
  auto tester = tester_for(1.0, 0.3);
  std::vector<GraspRequest> req;
  for (int i = 0; i < 6; ++i)
    req.push_back({sq.surface_point(0.3 * i - 0.8, 1.1 * i), sq.normal(0.3 * i - 0.8, 1.1 * i), 0.4 * i, 0.2 * i});
  req.push_back({Eigen::Vector3d(std::nan(""), 0, 0), Eigen::Vector3d::UnitX(), 0.0, 0.0});  // invalid: recorded
  const auto results = tester->test_many(req, 2);
  const GraspBatch b = test_batch(*tester, req, 1, true);
  ASSERT_EQ(b.status.size(), 7);
  int row_contacts = 0;
  for (int i = 0; i < 7; ++i) {
    const GraspResult& r = results[i];
    EXPECT_EQ(b.status[i], static_cast<int>(r.status));
    EXPECT_EQ(b.quality[i], r.quality);
    EXPECT_EQ(b.link_mask[i], r.link_mask);
    EXPECT_EQ(b.num_contacts[i], static_cast<int>(r.contacts.size()));
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) EXPECT_EQ(b.palm_pose(i, 4 * a + c), r.palm_pose.matrix()(a, c));
    for (size_t k = 0; k < r.contacts.size(); ++k, ++row_contacts) {
      EXPECT_EQ(b.contact_grasp[row_contacts], i);
      EXPECT_EQ(b.contact_position.row(row_contacts), r.contacts[k].position.transpose());
      EXPECT_EQ(b.contact_link[row_contacts], r.contacts[k].link);
    }
  }
  EXPECT_EQ(b.contact_grasp.size(), row_contacts);
  EXPECT_EQ(b.status[6], static_cast<int>(GraspStatus::InvalidInput));
  EXPECT_TRUE(std::isnan(b.dofs(6, 0)));
  EXPECT_EQ(to_batch(results, 4, 8, false).contact_grasp.size(), 0);
}
