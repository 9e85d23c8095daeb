#include "sqgrasp/grasp_tester.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <thread>

#include "detail/contact_patch.hpp"
#include "detail/fcl_geometry.hpp"
#include "detail/gjk.hpp"
#include "detail/mesh_distance.hpp"
#include "detail/proximity.hpp"
#include "sqgrasp/quality.hpp"

namespace sqgrasp {

const char* status_name(GraspStatus s) {
  switch (s) {
    case GraspStatus::Ok: return "ok";
    case GraspStatus::NoContact: return "no_contact";
    case GraspStatus::StartInCollision: return "start_in_collision";
    case GraspStatus::InvalidInput: return "invalid_input";
    case GraspStatus::StepLimit: return "step_limit";
    case GraspStatus::NoFingerContact: return "no_finger_contact";
  }
  return "unknown";
}

Eigen::Isometry3d palm_pose_on_surface(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double roll,
                                       double standoff) {
  const Eigen::Vector3d z = -normal.normalized();
  Eigen::Vector3d y0 = Eigen::Vector3d::UnitZ() - z.z() * z;
  if (y0.norm() < 1e-9) y0 = Eigen::Vector3d::UnitX() - z.x() * z;  // at a pole
  y0.normalize();
  const Eigen::Vector3d y = std::cos(roll) * y0 + std::sin(roll) * z.cross(y0);
  Eigen::Matrix3d r;
  r.col(0) = y.cross(z);
  r.col(1) = y;
  r.col(2) = z;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = r;
  pose.translation() = point + standoff * normal.normalized();
  return pose;
}

// What the tester precomputes about each hand body.
struct BodyGeometry {
  std::shared_ptr<detail::Bvh> bvh;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> vertices;  // body frame
  Faces faces;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normals;  // body frame, unit (0 if degenerate)
  std::vector<detail::ConvexPart> parts;  // the body's convex parts (exact distance queries)
  std::vector<int> face_part;             // part of each face of the merged mesh
  double radius = 0;  // max vertex distance from the body frame origin
  // Upper bounds of a vertex's distance from each joint axis up the chain: (joint, radius) pairs.
  std::vector<std::pair<int, double>> lever;
};

struct GraspTester::Impl {
  // The exact convex-part queries are used unless the options ask for FCL or a body's mesh is not its
  // parts laid end to end (what hand files give; anything else is measured with FCL on the mesh).
  bool exact = true;
  std::vector<BodyGeometry> bodies;
  std::vector<std::pair<int, int>> self_pairs;
  int spread_dof = -1;
};

GraspTester::GraspTester(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
                         TesterOptions options)
    : hand_(std::move(hand)), object_(std::move(object)), options_(options), impl_(std::make_unique<Impl>()) {
  if (!hand_) throw std::invalid_argument("hand must not be null");
  if (!object_) throw std::invalid_argument("object must not be null");
  if (!(options_.contact_threshold > 0.0) || !std::isfinite(options_.contact_threshold))
    throw std::invalid_argument("contact_threshold must be a positive finite distance (mm)");
  if (!(options_.start_distance >= 0.0) || !std::isfinite(options_.start_distance))
    throw std::invalid_argument("start_distance must be >= 0 and finite (mm)");
  if (!(options_.backoff_step > 0.0) || !(options_.max_backoff >= 0.0) || !std::isfinite(options_.max_backoff))
    throw std::invalid_argument("backoff_step must be > 0 and max_backoff >= 0 (mm)");
  if (options_.cone_edges < 3) throw std::invalid_argument("cone_edges must be >= 3");
  if (hand_->num_bodies() > 64) throw std::invalid_argument("hands with more than 64 bodies are not supported");

  const auto& joints = hand_->joints();
  for (int b = 0; b < hand_->num_bodies(); ++b) {
    const BodyModel& body = hand_->bodies()[b];
    BodyGeometry g;
    g.bvh = detail::make_bvh(body.mesh);
    g.vertices = body.mesh.vertices;
    g.faces = body.mesh.faces;
    for (const TriangleMesh& part : body.parts) g.parts.emplace_back(part);
    g.face_normals.setZero(g.faces.rows(), 3);
    for (Eigen::Index f = 0; f < g.faces.rows(); ++f) {
      const Eigen::Vector3d a = g.vertices.row(g.faces(f, 0)), b = g.vertices.row(g.faces(f, 1)),
                            c = g.vertices.row(g.faces(f, 2));
      const Eigen::Vector3d n = (b - a).cross(c - a);
      if (n.norm() > 0.0) g.face_normals.row(f) = n.normalized().transpose();
    }
    if (g.parts.empty()) throw std::invalid_argument("hand body " + body.name + " has no convex parts");
    {
      // The merged mesh must be the parts one after the other for the per-part contact search.
      Eigen::Index nf = 0, nv = 0;
      bool match = body.parts.size() <= 64;
      for (size_t p = 0; p < body.parts.size() && match; ++p) {
        const TriangleMesh& part = body.parts[p];
        if (nf + part.faces.rows() > g.faces.rows() || nv + part.vertices.rows() > g.vertices.rows()) {
          match = false;
          break;
        }
        match = (g.vertices.middleRows(nv, part.vertices.rows()).array() == part.vertices.array()).all() &&
                (g.faces.middleRows(nf, part.faces.rows()).array() == part.faces.array() + static_cast<int>(nv)).all();
        for (Eigen::Index f = 0; f < part.faces.rows(); ++f) g.face_part.push_back(static_cast<int>(p));
        nf += part.faces.rows();
        nv += part.vertices.rows();
      }
      if (!match || nf != g.faces.rows() || nv != g.vertices.rows()) impl_->exact = false;
    }
    for (Eigen::Index i = 0; i < g.vertices.rows(); ++i) g.radius = std::max(g.radius, g.vertices.row(i).norm());
    if (body.chain >= 0) {
      // A vertex of a body after joint k, seen from the origin of the frame joint k turns in, is at
      // a fixed distance rho (the turn is about an axis through that origin). Joints further up add
      // the constant origin-to-origin offsets sqrt(d^2 + a^2) of the joints in between.
      const ChainModel& chain = hand_->chains()[body.chain];
      const int idx = static_cast<int>(std::find(chain.joints.begin(), chain.joints.end(), body.joint) - chain.joints.begin());
      const JointModel& jk = joints[body.joint];
      const Eigen::Isometry3d fixed = dh_transform(0.0, jk.d, jk.a, jk.alpha);
      double rho = 0;
      for (Eigen::Index i = 0; i < g.vertices.rows(); ++i)
        rho = std::max(rho, (fixed * Eigen::Vector3d(g.vertices.row(i).transpose())).norm());
      double lever = rho;
      for (int m = idx; m >= 0; --m) {
        g.lever.emplace_back(chain.joints[m], lever);
        if (m > 0) {
          const JointModel& jm = joints[chain.joints[m - 1]];
          lever += std::hypot(jm.d, jm.a);
        }
      }
    }
    impl_->bodies.push_back(std::move(g));
  }
  if (options_.reference_distances) impl_->exact = false;
  impl_->self_pairs = hand_->self_collision_pairs();
  for (int d = 0; d < hand_->num_dofs(); ++d)
    if (hand_->dofs()[d].name == "spread") impl_->spread_dof = d;
  mu_.resize(hand_->num_bodies());
  for (int b = 0; b < hand_->num_bodies(); ++b) mu_[b] = static_friction(hand_->bodies()[b].material, object_->material());
}

GraspTester::~GraspTester() = default;

namespace {

using Clock = std::chrono::steady_clock;
// mm added to the contact threshold before a triangle pair is skipped as too far apart (rounding of
// the 15 feature tests is about 1e-13 mm at object sizes up to a metre).
constexpr double kSkipMargin = 1e-7;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// GraspIt!'s autoGrasp step (0.01 rad of DOF): the longest step a body sliding along the object takes.
constexpr double kSlideStep = 0.01;

// A distance measured at sweep parameter s with motion bound `bound` (mm per unit of s): until it is
// measured again, the gap is at least d - bound * (s_now - s).
struct CachedGap {
  double d = -1, s = 0, bound = 0;
  bool valid = false;
  double lower_bound(double s_now) const { return valid ? d - bound * (s_now - s) : -1.0; }
};

bool point_in_body(const Eigen::Vector3d& p, const BodyGeometry& g, const Eigen::Isometry3d& pose) {
  // Only used as a start-state containment test; the body's union of convex parts is tested as one
  // solid through its winding number, which is exact for any closed mesh.
  const Eigen::Vector3d q = pose.inverse() * p;
  if (q.norm() > g.radius) return false;
  return std::abs(winding_number(g.vertices, g.faces, q)) > 0.5;
}

}  // namespace

// The per-call workspace: everything mutable lives here (Pinocchio's Data).
struct Workspace {
  const HandModel& hand;
  const GraspObject& object;
  const GraspTester::Impl& impl;
  const TesterOptions& opt;
  HandState state;
  Eigen::Isometry3d palm;
  std::vector<Eigen::Isometry3d> poses;
  int queries = 0;

  // Exact distance queries: each body's parts posed at the current configuration (recomputed when
  // a body is queried after the poses changed) and where the last query of each part ended.
  int version = 0;
  std::vector<int> posed_version{};
  std::vector<Eigen::Isometry3d> posed_pose{};  // the pose each body's parts were last posed at
  std::vector<int> pose_generation{};           // per body: counts the reposings of its parts
  // Per body: the last object query's answer and the pose generation it was asked at. A body asked
  // again without having moved (a stopped finger in the contacts stage, the first close step after
  // the approach) gets that answer: the same minimum over the same triangles.
  std::vector<detail::MeshHit> object_hit{};
  std::vector<int> object_hit_generation{};
  std::vector<std::vector<detail::PosedPart>> posed{};
  std::vector<std::vector<detail::PartWarmStart>> warm{};
  std::vector<std::vector<int>> part_order{};      // per body: parts, the last closest first
  // Per self pair and part pair: where the last GJK between the two parts ended.
  struct PairWarm {
    int ia = 0, ib = 0;
    detail::GjkSimplex simplex;
  };
  std::vector<std::vector<PairWarm>> pair_warm{};

  void init_fast() {
    const size_t nb = impl.bodies.size();
    posed_version.assign(nb, -1);
    posed_pose.resize(nb);
    pose_generation.assign(nb, 0);
    object_hit.resize(nb);
    object_hit_generation.assign(nb, -1);
    posed.resize(nb);
    warm.resize(nb);
    part_order.resize(nb);
    for (size_t b = 0; b < nb; ++b) {
      const size_t np = impl.bodies[b].parts.size();
      posed[b].resize(np);
      warm[b].assign(np, {});
      part_order[b].resize(np);
      for (size_t p = 0; p < np; ++p) part_order[b][p] = static_cast<int>(p);
    }
    pair_warm.resize(impl.self_pairs.size());
    for (size_t k = 0; k < impl.self_pairs.size(); ++k) {
      const auto [a, b] = impl.self_pairs[k];
      pair_warm[k].assign(impl.bodies[a].parts.size() * impl.bodies[b].parts.size(), PairWarm{});
    }
  }
  // The palm and joints `poses` were computed for, so that only chains that moved are recomputed.
  Eigen::Isometry3d posed_palm{};
  Eigen::VectorXd posed_joints{};
  void update_poses() {
    if (posed_joints.size() == 0)
      hand.body_poses(palm, state.joints, poses);
    else
      hand.update_body_poses(palm, state.joints, posed_palm, posed_joints, poses);
    posed_palm = palm;
    posed_joints = state.joints;
    ++version;
  }
  const std::vector<detail::PosedPart>& posed_parts(int b) {
    if (posed_version[b] != version) {
      // A body whose chain did not move (the palm while closing, a stopped finger) gets a pose that
      // is bit for bit the one before, and so would its posed parts: only a changed pose is reposed.
      if (posed_version[b] < 0 || std::memcmp(posed_pose[b].data(), poses[b].data(), sizeof(double) * 16) != 0) {
        const auto& parts = impl.bodies[b].parts;
        for (size_t p = 0; p < parts.size(); ++p) posed[b][p].set(parts[p], poses[b]);
        posed_pose[b] = poses[b];
        ++pose_generation[b];
      }
      posed_version[b] = version;
    }
    return posed[b];
  }
  // Body b against the object: the smallest distance over its parts, 0 when one overlaps.
  detail::MeshHit fast_object_hit(int b) {
    const auto& pp = posed_parts(b);
    if (object_hit_generation[b] == pose_generation[b]) return object_hit[b];
    const auto& tree = object.collision().distance_tree;
    detail::MeshHit hit;
    auto& order = part_order[b];
    int closest = -1;
    for (size_t k = 0; k < order.size(); ++k) {
      const int p = order[k];
      if (tree.nearest(pp[p], warm[b][p], hit)) closest = static_cast<int>(k);
      if (hit.overlap) break;
    }
    if (closest > 0) std::rotate(order.begin(), order.begin() + closest, order.begin() + closest + 1);
    object_hit[b] = hit;
    object_hit_generation[b] = pose_generation[b];
    return hit;
  }
  double object_gap(int b) {
    Eigen::Vector3d on_hand, on_object;
    return object_gap(b, on_hand, on_object);
  }
  // Also the witness points: the closest point of the body and of the object (world frame).
  double object_gap(int b, Eigen::Vector3d& on_hand, Eigen::Vector3d& on_object) {
    ++queries;
    if (!impl.exact) {
      const auto r = detail::distance(*impl.bodies[b].bvh, poses[b], *object.collision().bvh, Eigen::Isometry3d::Identity());
      on_hand = r.point_a;
      on_object = r.point_b;
      return r.distance;
    }
    const detail::MeshHit hit = fast_object_hit(b);
    on_hand = hit.on_part;
    on_object = hit.on_mesh;
    return hit.overlap ? 0.0 : hit.distance;
  }
  // GraspIt!'s Contact::preventsMotion for a closing body: does the closing motion of the body's
  // point `on_hand` push into the object (a positive component along the separation direction)?
  // A contact the link slides along or moves away from does not stop its joints.
  bool closing_pushes_into(int b, const Eigen::Vector3d& on_hand, const Eigen::Vector3d& on_object,
                           const std::vector<char>& done) const {
    const Eigen::Vector3d sep = on_object - on_hand;
    const double len = sep.norm();
    if (!(len > 1e-9)) return true;  // no direction to judge by: be safe and stop
    const BodyModel& body = hand.bodies()[b];
    const ChainModel& chain = hand.chains()[body.chain];
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    for (size_t m = 0; m < chain.joints.size(); ++m) {
      const int j = chain.joints[m];
      const JointModel& jm = hand.joints()[j];
      if (!state.stopped[j] && !done[jm.dof]) {
        // Joint m turns about the z axis of the frame before it: the chain base, or link m-1.
        const Eigen::Isometry3d frame = m == 0 ? Eigen::Isometry3d(palm * chain.base) : poses[chain.bodies[m - 1]];
        const double rate = jm.ratio * hand.dofs()[jm.dof].close_velocity;
        v += rate * frame.linear().col(2).cross(on_hand - frame.translation());
      }
      if (j == body.joint) break;
    }
    return v.dot(sep / len) > 1e-9 * std::max(1.0, v.norm());
  }
  double pair_gap(int k) {
    ++queries;
    const auto [a, b] = impl.self_pairs[k];
    if (!impl.exact)
      return detail::distance(*impl.bodies[a].bvh, poses[a], *impl.bodies[b].bvh, poses[b]).distance;
    const auto& pa = posed_parts(a);
    const auto& pb = posed_parts(b);
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < pa.size(); ++i)
      for (size_t j = 0; j < pb.size(); ++j) {
        if ((pa[i].center - pb[j].center).norm() - pa[i].radius - pb[j].radius >= best) continue;
        auto& w = pair_warm[k][i * pb.size() + j];
        const detail::GjkResult r = detail::gjk_distance(pa[i].points(), pb[j].points(), w.simplex, w.ia, w.ib, best);
        if (r.cut) continue;
        w = {r.ia, r.ib, r.simplex};
        if (r.overlap) return 0.0;
        best = std::min(best, r.distance);
      }
    return best;
  }
  bool body_collides_with_object(int b) {
    const auto& col = object.collision();
    if (detail::overlap(*impl.bodies[b].bvh, poses[b], *col.bvh, Eigen::Isometry3d::Identity())) return true;
    // No surface crossing: still colliding if one solid lies inside the other.
    const BodyGeometry& g = impl.bodies[b];
    const Eigen::Vector3d v = poses[b] * Eigen::Vector3d(g.vertices.row(0).transpose());
    if ((v - object.center()).norm() <= object.max_radius() && object.contains(v)) return true;
    const Eigen::Vector3d o = object.mesh().vertices.row(0).transpose();
    return point_in_body(o, g, poses[b]);
  }
};

GraspResult GraspTester::run(const Eigen::Isometry3d& start, double spread) const {
  const auto t_place = Clock::now();
  GraspResult result;
  const HandModel& hand = *hand_;
  const TesterOptions& opt = options_;
  const double thr = opt.contact_threshold, target = 0.5 * opt.contact_threshold;
  const int nb = hand.num_bodies();

  Eigen::VectorXd dofs = Eigen::VectorXd::Zero(hand.num_dofs());
  if (impl_->spread_dof >= 0) dofs[impl_->spread_dof] = spread;
  Workspace ws{hand, *object_, *impl_, opt, hand.initial_state(dofs), start, {}, 0};
  ws.init_fast();
  ws.update_poses();
  const Eigen::Vector3d approach = (start.linear() * hand.approach_direction()).normalized();

  auto finish = [&](GraspStatus status) {
    result.status = status;
    result.dofs = ws.state.dofs;
    result.joints = ws.state.joints;
    result.breakaway = ws.state.breakaway;
    result.palm_pose = ws.palm;
    result.distance_queries = ws.queries;
    return result;
  };

  // 1. Place: back off along -approach until the open hand is clear of the object.
  for (;;) {
    bool colliding = false;
    for (int b = 0; b < nb && !colliding; ++b) colliding = ws.body_collides_with_object(b);
    if (!colliding) break;
    result.backoff += opt.backoff_step;
    if (result.backoff > opt.max_backoff + 1e-9) {
      result.times.place = seconds_since(t_place);
      return finish(GraspStatus::StartInCollision);
    }
    ws.palm.translation() -= opt.backoff_step * approach;
    ws.update_poses();
  }
  result.times.place = seconds_since(t_place);

  // 2. Approach: conservative advancement along the approach; every point of the hand moves exactly
  // the palm's distance, so a step shorter than the smallest gap can never pass through anything.
  const auto t_approach = Clock::now();
  {
    // Past this travel the object's bounding sphere is behind every point of the hand.
    double hand_min = std::numeric_limits<double>::infinity();
    for (int b = 0; b < nb; ++b) {
      const BodyGeometry& g = impl_->bodies[b];
      for (Eigen::Index i = 0; i < g.vertices.rows(); ++i)
        hand_min = std::min(hand_min, (ws.poses[b] * Eigen::Vector3d(g.vertices.row(i).transpose())).dot(approach));
    }
    const double max_travel = object_->center().dot(approach) + object_->max_radius() - hand_min + thr;
    std::vector<CachedGap> gaps(nb);
    double s = 0.0;
    bool touched = false;
    int iter = 0;
    while (!touched) {
      if (++iter > opt.max_iterations) {
        result.times.approach = seconds_since(t_approach);
        return finish(GraspStatus::StepLimit);
      }
      double step = max_travel - s;
      for (int b = 0; b < nb; ++b) {
        if (gaps[b].valid && gaps[b].lower_bound(s) - step >= target) continue;
        const double d = ws.object_gap(b);
        gaps[b] = {d, s, 1.0, true};
        if (d < thr) {
          touched = true;
          break;
        }
        step = std::min(step, d - target);
      }
      if (touched) break;
      if (step <= 0.0) {
        result.approach_distance = s;
        result.times.approach = seconds_since(t_approach);
        return finish(GraspStatus::NoContact);
      }
      s += step;
      ws.palm.translation() = start.translation() - result.backoff * approach + s * approach;
      ws.update_poses();
    }
    result.approach_distance = s;
  }
  result.times.approach = seconds_since(t_approach);

  // 3. Close: every finger DOF advances at its velocity along one shared parameter s. A body's
  // motion per unit s is bounded by the sum over its moving joints of |ratio * velocity| times its
  // lever about that joint (a chord is shorter than its arc), so conservative advancement applies.
  const auto t_close = Clock::now();
  {
    const auto& dof_models = hand.dofs();
    const auto& joint_models = hand.joints();
    const int nd = hand.num_dofs();
    std::vector<char> done(nd, 0);
    std::vector<CachedGap> obj_gaps(nb);
    std::vector<CachedGap> pair_gaps(impl_->self_pairs.size());
    std::vector<double> bound(nb);
    std::vector<char> sliding(nb, 0);
    // Reused every iteration (assignment keeps their storage): no allocation per step.
    Eigen::VectorXd next;
    HandState before;
    double s = 0.0;
    int iter = 0;
    for (;;) {
      if (++iter > opt.max_iterations) {
        result.close_iterations = iter;
        result.times.close = seconds_since(t_close);
        return finish(GraspStatus::StepLimit);
      }
      // Which DOFs still close, and how far until the first reaches its limit.
      double step = std::numeric_limits<double>::infinity();
      bool any = false;
      for (int d = 0; d < nd; ++d) {
        const double v = dof_models[d].close_velocity;
        if (done[d] || !(v > 0.0) || !hand.dof_can_close(ws.state, d)) {
          done[d] = 1;
          continue;
        }
        const double room = (dof_models[d].max - ws.state.dofs[d]) / v;
        if (room <= 1e-12) {
          done[d] = 1;
          continue;
        }
        any = true;
        step = std::min(step, room);
      }
      if (!any) break;
      for (int b = 0; b < nb; ++b) {
        bound[b] = 0.0;
        for (const auto& [j, lever] : impl_->bodies[b].lever) {
          const JointModel& jm = joint_models[j];
          if (ws.state.stopped[j] || done[jm.dof]) continue;
          bound[b] += std::abs(jm.ratio * dof_models[jm.dof].close_velocity) * lever;
        }
      }
      bool event = false;
      std::fill(sliding.begin(), sliding.end(), 0);
      for (int b = 0; b < nb && !event; ++b) {
        if (bound[b] <= 0.0) continue;
        CachedGap& g = obj_gaps[b];
        if (g.valid && (g.lower_bound(s) - target) / bound[b] >= step) continue;
        Eigen::Vector3d on_hand, on_object;
        const double d = ws.object_gap(b, on_hand, on_object);
        g = {d, s, bound[b], true};
        if (d < thr) {
          if (ws.closing_pushes_into(b, on_hand, on_object, done)) {
            hand.stop_from_body(ws.state, b);
            event = true;
          } else {
            // Touching but moving along or away: keep going, in steps no longer than GraspIt!'s
            // autoGrasp step, each checked for overlap below.
            sliding[b] = 1;
            step = std::min(step, std::max(0.5 * d / bound[b], kSlideStep));
          }
        } else {
          step = std::min(step, (d - target) / bound[b]);
        }
      }
      for (size_t p = 0; p < impl_->self_pairs.size() && !event; ++p) {
        const auto [a, b] = impl_->self_pairs[p];
        const double bb = bound[a] + bound[b];
        if (bb <= 0.0) continue;
        CachedGap& g = pair_gaps[p];
        if (g.valid && (g.lower_bound(s) - target) / bb >= step) continue;
        const double d = ws.pair_gap(static_cast<int>(p));
        g = {d, s, bb, true};
        if (d < thr) {
          // A link touching another link stops both (GraspIt!).
          hand.stop_from_body(ws.state, a);
          hand.stop_from_body(ws.state, b);
          event = true;
        } else {
          step = std::min(step, (d - target) / bb);
        }
      }
      if (event) continue;  // the moving set changed: recompute bounds before stepping
      const bool any_sliding = std::find(sliding.begin(), sliding.end(), 1) != sliding.end();
      if (any_sliding) before = ws.state;
      for (int halvings = 0;; ++halvings) {
        next = ws.state.dofs;
        for (int d = 0; d < nd; ++d)
          if (!done[d]) next[d] = std::min(dof_models[d].max, next[d] + dof_models[d].close_velocity * step);
        hand.advance(ws.state, next);
        ws.update_poses();
        if (!any_sliding) break;
        // A sliding body's step is not covered by its distance bound: check it did not run into the
        // object; if it did, halve the step; a body that cannot move at all is stopped.
        int overlapping = -1;
        for (int b = 0; b < nb && overlapping < 0; ++b)
          if (sliding[b] && !(ws.object_gap(b) > 0.0)) overlapping = b;
        if (overlapping < 0) break;
        ws.state = before;
        ws.update_poses();
        step *= 0.5;
        if (halvings >= 30) {
          hand.stop_from_body(ws.state, overlapping);
          step = 0.0;
          break;
        }
      }
      s += step;
    }
    result.close_iterations = iter;
  }
  result.times.close = seconds_since(t_close);

  // 4. Contacts: every hand body within the threshold of the object, GraspIt!'s 15 feature tests
  // per close triangle pair, then merged and reduced to patch corners.
  const auto t_contacts = Clock::now();
  result.min_gap = std::numeric_limits<double>::infinity();
  const auto& col = object_->collision();
  const auto& ov = object_->mesh().vertices;
  const auto& of = object_->mesh().faces;
  std::vector<int> candidates;
  for (int b = 0; b < nb; ++b) {
    detail::MeshHit hit;
    if (!impl_->exact) {
      hit.distance = ws.object_gap(b);
    } else {
      ++ws.queries;
      hit = ws.fast_object_hit(b);
      if (hit.overlap) hit.distance = 0.0;
    }
    const double d = hit.distance;
    result.min_gap = std::min(result.min_gap, d);
    if (d >= thr) continue;
    const BodyGeometry& g = impl_->bodies[b];
    Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> wv(g.vertices.rows(), 3);
    Eigen::AlignedBox3d body_box;
    for (Eigen::Index i = 0; i < wv.rows(); ++i) {
      wv.row(i) = (ws.poses[b] * Eigen::Vector3d(g.vertices.row(i).transpose())).transpose();
      body_box.extend(Eigen::Vector3d(wv.row(i).transpose()));
    }
    std::vector<Eigen::AlignedBox3d> tri_boxes(g.faces.rows());
    for (Eigen::Index t = 0; t < g.faces.rows(); ++t)
      for (int k = 0; k < 3; ++k) tri_boxes[t].extend(Eigen::Vector3d(wv.row(g.faces(t, k)).transpose()));
    candidates.clear();
    std::vector<std::uint64_t> part_mask;  // exact path: which parts each candidate face is close to
    if (impl_->exact) {
      // Faces closer than the threshold to some part (lossless: a face farther than that from a part
      // is farther from each of its triangles), each with the parts it is close to.
      const auto& pp = ws.posed_parts(b);
      std::vector<std::pair<int, int>> face_parts;
      for (size_t p = 0; p < pp.size(); ++p) {
        const size_t first = candidates.size();
        col.distance_tree.within(pp[p], thr + kSkipMargin, candidates, &hit);
        for (size_t i = first; i < candidates.size(); ++i) face_parts.emplace_back(candidates[i], static_cast<int>(p));
      }
      std::sort(face_parts.begin(), face_parts.end());
      candidates.clear();
      for (const auto& [f, p] : face_parts) {
        if (candidates.empty() || candidates.back() != f) {
          candidates.push_back(f);
          part_mask.push_back(0);
        }
        part_mask.back() |= std::uint64_t{1} << p;
      }
    } else {
      Eigen::AlignedBox3d query = body_box;
      query.min().array() -= thr;
      query.max().array() += thr;
      col.tree.query(query, candidates);
      std::sort(candidates.begin(), candidates.end());
    }
    std::vector<detail::RawContact> raw;
    for (size_t ci = 0; ci < candidates.size(); ++ci) {
      const int f = candidates[ci];
      const std::uint64_t mask = impl_->exact ? part_mask[ci] : ~std::uint64_t{0};
      const Eigen::Vector3d A = ov.row(of(f, 0)), B = ov.row(of(f, 1)), C = ov.row(of(f, 2));
      const Eigen::Vector3d fn = object_->face_normals().row(f);
      Eigen::AlignedBox3d fb;
      fb.extend(A).extend(B).extend(C);
      fb.min().array() -= thr;
      fb.max().array() += thr;
      const Eigen::Vector3d O[3] = {A, B, C};
      const double f_off = fn.dot(A);
      for (Eigen::Index t = 0; t < g.faces.rows(); ++t) {
        if (impl_->exact && !((mask >> g.face_part[t]) & 1)) continue;
        if (!tri_boxes[t].intersects(fb)) continue;
        const Eigen::Vector3d H[3] = {wv.row(g.faces(t, 0)).transpose(), wv.row(g.faces(t, 1)).transpose(),
                                      wv.row(g.faces(t, 2)).transpose()};
        if (impl_->exact) {
          // Lossless skips: a triangle lying entirely beyond thr on one side of the other's plane has
          // every point farther than thr from the other, so none of its 15 feature pairs is kept.
          // `reach` adds a margin far above rounding, so only pairs that are surely apart are skipped.
          const double reach = thr + kSkipMargin;
          const double s0 = fn.dot(H[0]) - f_off, s1 = fn.dot(H[1]) - f_off, s2 = fn.dot(H[2]) - f_off;
          if (std::min({s0, s1, s2}) > reach || std::max({s0, s1, s2}) < -reach) continue;
          const Eigen::Vector3d hn = ws.poses[b].linear() * Eigen::Vector3d(g.face_normals.row(t).transpose());
          if (hn.squaredNorm() > 0.5) {
            const double h_off = hn.dot(H[0]);
            const double o0 = hn.dot(A) - h_off, o1 = hn.dot(B) - h_off, o2 = hn.dot(C) - h_off;
            if (std::min({o0, o1, o2}) > reach || std::max({o0, o1, o2}) < -reach) continue;
          }
        }
        auto keep = [&](const Eigen::Vector3d& on_obj, const Eigen::Vector3d& on_hand) {
          const double gap = (on_obj - on_hand).norm();
          if (gap < thr) raw.push_back({on_obj, on_hand, gap, fn, f});
        };
        for (int k = 0; k < 3; ++k) keep(detail::closest_point_on_triangle(H[k], A, B, C), H[k]);
        for (int k = 0; k < 3; ++k) keep(O[k], detail::closest_point_on_triangle(O[k], H[0], H[1], H[2]));
        for (int i = 0; i < 3; ++i)
          for (int k = 0; k < 3; ++k) {
            Eigen::Vector3d c1, c2;
            detail::closest_points_segments(O[i], O[(i + 1) % 3], H[k], H[(k + 1) % 3], c1, c2);
            keep(c1, c2);
          }
      }
    }
    if (raw.empty()) {
      // A gap below the threshold but no feature pair found; the nearest pair is then the contact.
      if (!impl_->exact) {
        const auto dr = detail::distance(*g.bvh, ws.poses[b], *col.bvh, Eigen::Isometry3d::Identity());
        hit.on_part = dr.point_a;
        hit.on_mesh = dr.point_b;
      }
      raw.push_back({hit.on_mesh, hit.on_part, d, (hit.on_mesh - object_->center()).normalized()});
    }
    for (const auto& pc : detail::reduce_contacts(std::move(raw), opt.merge_distance)) {
      Contact c;
      c.position = pc.position;
      c.normal = pc.normal;
      c.gap = pc.gap;
      c.body = b;
      c.mu = mu_[b];
      result.contacts.push_back(c);
    }
    result.bodies_in_contact |= (std::uint64_t{1} << b);
  }
  result.times.contacts = seconds_since(t_contacts);

  // 5. Quality.
  const auto t_quality = Clock::now();
  if (opt.compute_quality) {
    QualityOptions q;
    q.cone_edges = opt.cone_edges;
    q.compute_volume = opt.compute_volume;
    const QualityResult qr = grasp_quality(result.contacts, object_->center(), object_->max_radius(), q);
    result.quality = qr.epsilon;
    result.volume = qr.volume;
  }
  result.times.quality = seconds_since(t_quality);
  // A grasp is one only if a finger holds: with the palm alone in contact the hand closed on air (a mesh
  // far smaller than the hand, e.g. metres read as mm). Its epsilon is 0 either way; the status says why.
  bool finger_touches = false;
  for (int b = 0; b < hand_->num_bodies(); ++b)
    finger_touches = finger_touches || (((result.bodies_in_contact >> b) & 1U) && hand_->bodies()[b].chain >= 0);
  return finish(finger_touches ? GraspStatus::Ok : GraspStatus::NoFingerContact);
}

GraspResult GraspTester::test(const GraspRequest& r) const {
  if (!r.point.allFinite()) throw std::invalid_argument("point must be finite");
  if (!r.normal.allFinite() || r.normal.norm() < 1e-9) throw std::invalid_argument("normal must be finite and non-zero");
  if (std::abs(r.normal.norm() - 1.0) > 1e-6) throw std::invalid_argument("normal must be a unit vector (|n| within 1e-6 of 1)");
  if (!std::isfinite(r.roll)) throw std::invalid_argument("roll must be finite");
  if (!std::isfinite(r.spread)) throw std::invalid_argument("spread must be finite");
  return run(palm_pose_on_surface(r.point, r.normal, r.roll, options_.start_distance), r.spread);
}

GraspResult GraspTester::test_pose(const Eigen::Isometry3d& palm_pose, double spread) const {
  if (!palm_pose.matrix().allFinite()) throw std::invalid_argument("palm_pose must be finite");
  const Eigen::Matrix3d r = palm_pose.linear();
  if ((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 || r.determinant() < 0.0)
    throw std::invalid_argument("palm_pose must be a rigid transform (orthonormal rotation, det +1)");
  if (!std::isfinite(spread)) throw std::invalid_argument("spread must be finite");
  return run(palm_pose, spread);
}

std::vector<GraspResult> GraspTester::test_many(const std::vector<GraspRequest>& requests, int threads) const {
  std::vector<GraspResult> out(requests.size());
  const int n = static_cast<int>(requests.size());
  int nt = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  nt = std::max(1, std::min(nt, n));
  std::atomic<int> next{0};
  auto work = [&]() {
    for (int i = next++; i < n; i = next++) {
      try {
        out[i] = test(requests[i]);
      } catch (const std::exception&) {
        out[i] = GraspResult{};
        out[i].status = GraspStatus::InvalidInput;
      }
    }
  };
  if (nt == 1) {
    work();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < nt; ++t) pool.emplace_back(work);
    for (auto& th : pool) th.join();
  }
  return out;
}

}  // namespace sqgrasp
