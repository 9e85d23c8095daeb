// The grasp tester's stages run one at a time on a workspace set up by hand (detail/tester_stages.hpp),
// each against an independent expectation: the analytic stop of an approach onto a box face, FCL's
// collide and distance for place and close, and the two distance back-ends against each other.
#include <gtest/gtest.h>

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "detail/contact_search.hpp"
#include "detail/fcl_geometry.hpp"
#include "detail/tester_model.hpp"
#include "detail/tester_stages.hpp"
#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/primitives.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;
using detail::TesterModel;
using detail::Workspace;

namespace {
constexpr double kPi = 3.14159265358979323846;

std::shared_ptr<const HandModel> barrett() {
  static auto hand = std::make_shared<const HandModel>(HandModel::barrett());
  return hand;
}

std::shared_ptr<const GraspObject> box_object(double half) {
  return std::make_shared<const GraspObject>(
      box_mesh(Eigen::Vector3d::Constant(-half), Eigen::Vector3d::Constant(half)), Material::Metal);
}

std::shared_ptr<const GraspObject> superquadric_object(double e1, double e2) {
  return std::make_shared<const GraspObject>(Superquadric(e1, e2).mesh(25), Material::Metal);
}

std::unique_ptr<TesterModel> model_for(std::shared_ptr<const GraspObject> object, bool reference = false) {
  TesterOptions opt;
  opt.reference_distances = reference;
  return std::make_unique<TesterModel>(barrett(), std::move(object), opt);
}

// FCL's distance and collide between hand link b at ws.poses[b] and the object, on the meshes.
double fcl_gap(const TesterModel& m, const Workspace& ws, int b) {
  return detail::distance(*m.links[b].bvh, ws.poses[b], *m.object.collision().bvh, Eigen::Isometry3d::Identity())
      .distance;
}
bool fcl_collides(const TesterModel& m, const Workspace& ws, int b) {
  return detail::overlap(*m.links[b].bvh, ws.poses[b], *m.object.collision().bvh, Eigen::Isometry3d::Identity());
}

// Place, then approach: the workspace at the end of the approach (its status in `status`).
Workspace approached(const TesterModel& m, const Eigen::Isometry3d& start, double spread, GraspResult& r) {
  Workspace ws(m, start, spread);
  EXPECT_FALSE(detail::place(m, ws, r).has_value());
  const auto end = detail::approach(m, ws, r);
  EXPECT_FALSE(end.has_value()) << status_name(*end);
  return ws;
}
}  // namespace

TEST(TesterStages, ModelNamesItsDistanceBackend) {
  const auto exact = model_for(box_object(60));
  const auto fcl = model_for(box_object(60), true);
  EXPECT_EQ(exact->distance->kind(), DistanceBackendKind::ExactParts);
  EXPECT_EQ(fcl->distance->kind(), DistanceBackendKind::FclReference);
  GraspTester t(barrett(), box_object(60));
  EXPECT_EQ(t.distance_backend(), DistanceBackendKind::ExactParts);
  EXPECT_STREQ(distance_backend_name(t.distance_backend()), "exact_parts");
  TesterOptions opt;
  opt.reference_distances = true;
  EXPECT_STREQ(distance_backend_name(GraspTester(barrett(), box_object(60), opt).distance_backend()), "fcl_reference");
}

TEST(TesterStages, ApproachOntoABoxFaceStopsAtTheAnalyticDistance) {
  // A box face far wider than the hand, approached head on: the first point to touch is the hand's
  // vertex farthest along the approach, so the analytic travel is the face's offset less that vertex's
  // projection, and the stage must stop within the threshold short of it (never past it).
  const double half = 400.0;
  for (bool reference : {false, true}) {
    const auto m = model_for(box_object(half), reference);
    for (double spread : {0.0, 0.6, kPi / 2}) {
      for (double roll : {0.0, 0.4}) {
        const Eigen::Isometry3d start =
            palm_pose_on_surface(Eigen::Vector3d(half, 10, -20), Eigen::Vector3d::UnitX(), roll, 200.0);
        Workspace ws(*m, start, spread);
        GraspResult r;
        ASSERT_FALSE(detail::place(*m, ws, r).has_value());
        double reach = -std::numeric_limits<double>::infinity();  // hand's farthest point along the approach
        for (int b = 0; b < m->hand.num_links(); ++b)
          for (Eigen::Index i = 0; i < m->links[b].vertices.rows(); ++i)
            reach = std::max(reach,
                             (ws.poses[b] * Eigen::Vector3d(m->links[b].vertices.row(i).transpose())).dot(ws.approach));
        // The approach is -x, the face is x = half: the gap is reach - (-half) measured along -x.
        const double analytic = -half - reach;
        ASSERT_GT(analytic, 0.0);
        ASSERT_FALSE(detail::approach(*m, ws, r).has_value());
        const double thr = m->options.contact_threshold;
        EXPECT_LE(r.approach_distance, analytic) << "reference " << reference << " spread " << spread;
        EXPECT_GT(r.approach_distance, analytic - thr) << "reference " << reference << " spread " << spread;
        double gap = std::numeric_limits<double>::infinity();
        for (int b = 0; b < m->hand.num_links(); ++b) gap = std::min(gap, fcl_gap(*m, ws, b));
        EXPECT_NEAR(gap, analytic - r.approach_distance, 1e-9);
      }
    }
  }
}

TEST(TesterStages, PlaceBacksOffToTheFirstClearStep) {
  // Palm face at the centre of a sphere: the open hand starts inside and backs off in whole steps;
  // FCL sees no collision at the end, and a collision (or containment) one step earlier.
  const auto m = model_for(superquadric_object(1.0, 1.0));
  const Eigen::Isometry3d start = palm_pose_on_surface(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.3, 0.0);
  Workspace ws(*m, start, 0.5);
  GraspResult r;
  ASSERT_FALSE(detail::place(*m, ws, r).has_value());
  EXPECT_GT(r.backoff, 80.0);
  EXPECT_NEAR(std::fmod(r.backoff, m->options.backoff_step), 0.0, 1e-9);
  for (int b = 0; b < m->hand.num_links(); ++b) EXPECT_FALSE(fcl_collides(*m, ws, b)) << b;
  ws.palm.translation() += m->options.backoff_step * ws.approach;
  ws.update_poses(m->hand);
  bool before = false;
  for (int b = 0; b < m->hand.num_links(); ++b) before = before || detail::link_collides_with_object(*m, ws, b);
  EXPECT_TRUE(before);
}

TEST(TesterStages, PlaceAndApproachBoundTheObjectByItsVerticesNotItsTorqueScale) {
  // A given torque scale (GraspObject's centre-of-mass constructor) may be far below the object's
  // extent: the open hand inside a sphere of radius 300 mm must still be seen inside and backed off
  // as far as with the default scale, and the grasp must come out the same but for its epsilon.
  const TriangleMesh mesh = Superquadric(1.0, 1.0, Eigen::Vector3d::Ones(), 600.0).mesh(25);
  const auto plain = std::make_shared<const GraspObject>(mesh, Material::Metal);
  const auto scaled = std::make_shared<const GraspObject>(mesh, Material::Metal, plain->center(), 1.0);
  const auto mp = model_for(plain), ms = model_for(scaled);
  EXPECT_EQ(mp->object_radius, plain->max_radius());
  EXPECT_EQ(ms->object_radius, plain->max_radius());
  const Eigen::Isometry3d start = palm_pose_on_surface(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), 0.0, 0.0);
  TesterOptions opt;
  opt.max_backoff = 1000.0;
  const GraspResult rp = GraspTester(barrett(), plain, opt).test_pose(start, 0.5);
  const GraspResult rs = GraspTester(barrett(), scaled, opt).test_pose(start, 0.5);
  ASSERT_EQ(rp.status, GraspStatus::Ok);
  EXPECT_GT(rp.backoff, 250.0);
  EXPECT_EQ(rs.status, rp.status);
  EXPECT_EQ(rs.backoff, rp.backoff);
  EXPECT_EQ(rs.contacts.size(), rp.contacts.size());
  EXPECT_TRUE(rs.joints == rp.joints);
}

TEST(TesterStages, CloseStopsEachFingerWhereFclSaysItTouches) {
  // Close from fixed palm poses on a sphere and a box: every finger ends either touching the object
  // (FCL's distance of one of its links within the threshold, and positive), against another link,
  // or with its DOF at the limit; no link penetrates.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int touching = 0;
  for (int shape = 0; shape < 2; ++shape) {
    const auto m = model_for(shape == 0 ? superquadric_object(1.0, 1.0) : box_object(45));
    const HandModel& h = m->hand;
    for (int k = 0; k < 12; ++k) {
      const double eta = (U(rng) - 0.5) * 1.2, omega = (U(rng) * 2 - 1) * kPi;
      const Eigen::Vector3d n =
          Eigen::Vector3d(std::cos(eta) * std::cos(omega), std::cos(eta) * std::sin(omega), std::sin(eta));
      const Eigen::Isometry3d start = palm_pose_on_surface(40.0 * n, n, U(rng) * 2 * kPi, 50.0);
      GraspResult r;
      Workspace ws = approached(*m, start, U(rng) * kPi / 2, r);
      ASSERT_FALSE(detail::close(*m, ws, r).has_value());
      const double thr = m->options.contact_threshold;
      for (int b = 0; b < h.num_links(); ++b) EXPECT_GT(fcl_gap(*m, ws, b), 0.0) << "link " << b;
      for (size_t c = 0; c < h.chains().size(); ++c) {
        const ChainModel& chain = h.chains()[c];
        double chain_gap = std::numeric_limits<double>::infinity();
        for (int b : chain.links) chain_gap = std::min(chain_gap, fcl_gap(*m, ws, b));
        bool at_limit = false, self_touch = false;
        for (int j : chain.joints) {
          const int d = h.joints()[j].dof;
          if (h.dofs()[d].close_velocity > 0.0) at_limit = at_limit || ws.state.dofs[d] >= h.dofs()[d].max - 1e-9;
        }
        for (size_t p = 0; p < m->self_pairs.size(); ++p) {
          const auto [a, b] = m->self_pairs[p];
          const bool mine = std::count(chain.links.begin(), chain.links.end(), a) ||
                            std::count(chain.links.begin(), chain.links.end(), b);
          if (mine && detail::distance(*m->links[a].bvh, ws.poses[a], *m->links[b].bvh, ws.poses[b]).distance < thr)
            self_touch = true;
        }
        if (chain_gap < thr) ++touching;
        EXPECT_TRUE(chain_gap < thr || at_limit || self_touch)
            << "shape " << shape << " grasp " << k << " chain " << c << ": gap " << chain_gap;
      }
    }
  }
  EXPECT_GT(touching, 24);
}

TEST(TesterStages, BackendsAgreeStageByStage) {
  // The same grasps through each stage with each back-end: the same stops, configurations to
  // rounding, the same number of distance queries, the same contacts.
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const auto object = superquadric_object(0.3, 1.0);
  const auto exact = model_for(object, false);
  const auto fcl = model_for(object, true);
  const Superquadric sq(0.3, 1.0);
  int compared = 0;
  for (int k = 0; k < 30; ++k) {
    const double eta = (U(rng) - 0.5) * kPi, omega = (U(rng) * 2 - 1) * kPi;
    const Eigen::Isometry3d start =
        palm_pose_on_surface(sq.surface_point(eta, omega), sq.normal(eta, omega), U(rng) * 2 * kPi, 50.0);
    const double spread = U(rng) * kPi / 2;
    Workspace we(*exact, start, spread), wf(*fcl, start, spread);
    GraspResult re, rf;
    ASSERT_EQ(detail::place(*exact, we, re), detail::place(*fcl, wf, rf));
    EXPECT_EQ(re.backoff, rf.backoff);
    const auto ae = detail::approach(*exact, we, re), af = detail::approach(*fcl, wf, rf);
    ASSERT_EQ(ae, af) << k;
    EXPECT_NEAR(re.approach_distance, rf.approach_distance, 1e-9) << k;
    EXPECT_EQ(we.queries, wf.queries) << k;
    if (ae) continue;
    ASSERT_EQ(detail::close(*exact, we, re), detail::close(*fcl, wf, rf));
    EXPECT_EQ(re.close_iterations, rf.close_iterations) << k;
    EXPECT_EQ(we.queries, wf.queries) << k;
    EXPECT_LT((we.state.joints - wf.state.joints).cwiseAbs().maxCoeff(), 1e-9) << k;
    detail::collect_contacts(*exact, we, re);
    detail::collect_contacts(*fcl, wf, rf);
    EXPECT_EQ(re.link_mask, rf.link_mask) << k;
    ASSERT_EQ(re.contacts.size(), rf.contacts.size()) << k;
    for (size_t c = 0; c < re.contacts.size(); ++c) {
      EXPECT_EQ(re.contacts[c].link, rf.contacts[c].link);
      EXPECT_LT((re.contacts[c].position - rf.contacts[c].position).norm(), 1e-6);
    }
    EXPECT_EQ(detail::score(*exact, re), detail::score(*fcl, rf));
    EXPECT_NEAR(re.quality, rf.quality, 1e-9);
    ++compared;
  }
  EXPECT_GT(compared, 20);
}

TEST(ContactSearch, PartMasksAndSkipsLoseNoFeaturePair) {
  // The exact back-end's candidates (faces near each part, plane skips) against the reference's (every
  // face in the link's box, no skips): the same raw feature pairs, in the same order, for every link
  // near the object after closing.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const auto object = superquadric_object(1.0, 0.3);
  const auto m = model_for(object);
  const detail::FclReferenceBackend reference;
  const Superquadric sq(1.0, 0.3);
  size_t pairs = 0;
  for (int k = 0; k < 20; ++k) {
    const double eta = (U(rng) - 0.5) * kPi, omega = (U(rng) * 2 - 1) * kPi;
    const Eigen::Isometry3d start =
        palm_pose_on_surface(sq.surface_point(eta, omega), sq.normal(eta, omega), U(rng) * 2 * kPi, 50.0);
    GraspResult r;
    Workspace ws(*m, start, U(rng) * kPi / 2);
    if (detail::place(*m, ws, r) || detail::approach(*m, ws, r) || detail::close(*m, ws, r)) continue;
    const double thr = m->options.contact_threshold;
    for (int b = 0; b < m->hand.num_links(); ++b) {
      const detail::MeshHit hit = m->distance->contact_hit(*m, ws, b);
      if (hit.distance >= thr) continue;
      detail::ContactCandidates ce, cf;
      m->distance->contact_candidates(*m, ws, b, hit, thr, ce);
      reference.contact_candidates(*m, ws, b, hit, thr, cf);
      EXPECT_TRUE(ce.skip_apart);
      EXPECT_FALSE(cf.skip_apart);
      EXPECT_LE(ce.faces.size(), cf.faces.size());
      std::vector<detail::RawContact> re, rf;
      detail::find_feature_pairs(m->links[b], ws.poses[b], m->object, ce, thr, re);
      detail::find_feature_pairs(m->links[b], ws.poses[b], m->object, cf, thr, rf);
      ASSERT_EQ(re.size(), rf.size()) << "grasp " << k << " link " << b;
      for (size_t i = 0; i < re.size(); ++i) {
        EXPECT_EQ(re[i].face, rf[i].face);
        EXPECT_EQ(re[i].gap, rf[i].gap);
        EXPECT_TRUE(re[i].on_object == rf[i].on_object && re[i].on_hand == rf[i].on_hand);
        EXPECT_LT(re[i].gap, thr);
      }
      pairs += re.size();
    }
  }
  EXPECT_GT(pairs, 100u);
}
