#include "detail/tester_stages.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "detail/contact_patch.hpp"
#include "detail/contact_search.hpp"
#include "detail/fcl_geometry.hpp"
#include "sqgrasp/quality.hpp"

namespace sqgrasp::detail {

namespace {

// GraspIt!'s autoGrasp step (0.01 rad of DOF): the longest step a link sliding along the object takes.
constexpr double kSlideStep = 0.01;

// A distance measured at sweep parameter s with motion bound `bound` (mm per unit of s): until it is
// measured again, the gap is at least d - bound * (s_now - s).
struct CachedGap {
  double d = -1, s = 0, bound = 0;
  bool valid = false;
  double lower_bound(double s_now) const { return valid ? d - bound * (s_now - s) : -1.0; }
};

bool point_in_link(const Eigen::Vector3d& p, const LinkGeometry& g, const Eigen::Isometry3d& pose) {
  // Only used as a start-state containment test; the link's union of convex parts is tested as one
  // solid through its winding number, which is exact for any closed mesh.
  const Eigen::Vector3d q = pose.inverse() * p;
  if (q.norm() > g.radius) return false;
  return std::abs(winding_number(g.vertices, g.faces, q)) > 0.5;
}

double object_gap(const TesterModel& m, Workspace& ws, int b) {
  Eigen::Vector3d on_hand, on_object;
  return m.distance->object_gap(m, ws, b, on_hand, on_object);
}

// GraspIt!'s Contact::preventsMotion for a closing link: does the closing motion of the link's
// point `on_hand` push into the object (a positive component along the separation direction)?
// A contact the link slides along or moves away from does not stop its joints.
bool closing_pushes_into(const HandModel& hand, const Workspace& ws, int b, const Eigen::Vector3d& on_hand,
                         const Eigen::Vector3d& on_object, const std::vector<char>& done) {
  const Eigen::Vector3d sep = on_object - on_hand;
  const double len = sep.norm();
  if (!(len > 1e-9)) return true;  // no direction to judge by: be safe and stop
  const LinkModel& link = hand.links()[b];
  const ChainModel& chain = hand.chains()[link.chain];
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < chain.joints.size(); ++k) {
    const int j = chain.joints[k];
    const JointModel& jm = hand.joints()[j];
    if (!ws.state.stopped[j] && !done[jm.dof]) {
      // A DH joint k turns about the z axis of the frame before it: the chain base, or link k-1. A
      // general one turns about (or slides along) its axis in its joint frame, frame before * origin.
      const Eigen::Isometry3d frame = k == 0 ? Eigen::Isometry3d(ws.palm * chain.base) : ws.poses[chain.links[k - 1]];
      const double rate = jm.ratio * hand.dofs()[jm.dof].close_velocity;
      if (jm.type == JointType::DH) {
        v += rate * frame.linear().col(2).cross(on_hand - frame.translation());
      } else {
        const Eigen::Isometry3d joint_frame = frame * jm.origin;
        const Eigen::Vector3d w = joint_frame.linear() * jm.axis;
        if (jm.type == JointType::Revolute)
          v += rate * w.cross(on_hand - joint_frame.translation());
        else
          v += rate * w;
      }
    }
    if (j == link.joint) break;
  }
  return v.dot(sep / len) > 1e-9 * std::max(1.0, v.norm());
}

// Which DOFs still close (the others marked done; false when none does), and in `step` the sweep
// parameter until the first of them reaches its limit.
bool closing_room(const HandModel& hand, const Workspace& ws, std::vector<char>& done, double& step) {
  const auto& dof_models = hand.dofs();
  step = std::numeric_limits<double>::infinity();
  bool any = false;
  for (int d = 0; d < hand.num_dofs(); ++d) {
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
  return any;
}

// A link's motion per unit of the close parameter: the sum over its moving joints of
// |ratio * velocity| times its lever about that joint (a chord is shorter than its arc), the lever 1
// for a prismatic joint (chain_levers in tester_model.cpp says why this bounds every configuration).
void motion_bounds(const TesterModel& m, const Workspace& ws, const std::vector<char>& done,
                   std::vector<double>& bound) {
  const auto& dof_models = m.hand.dofs();
  const auto& joint_models = m.hand.joints();
  for (size_t b = 0; b < bound.size(); ++b) {
    bound[b] = 0.0;
    for (const auto& [j, lever] : m.links[b].lever) {
      const JointModel& jm = joint_models[j];
      if (ws.state.stopped[j] || done[jm.dof]) continue;
      bound[b] += std::abs(jm.ratio * dof_models[jm.dof].close_velocity) * lever;
    }
  }
}

// The close stage's state between iterations.
struct CloseSweep {
  std::vector<char> done;
  std::vector<CachedGap> obj_gaps, pair_gaps;
  std::vector<double> bound;
  std::vector<char> sliding;
  // Reused every iteration (assignment keeps their storage): no allocation per step.
  Eigen::VectorXd next;
  HandState before;
  double s = 0.0;
};

// Shortens `step` to what every moving link's gap allows. True when a link touched in a way that
// changes the moving set (a link pushing into the object, or touching another link): its joints are
// stopped and nothing moved.
bool limit_step(const TesterModel& m, Workspace& ws, CloseSweep& c, double& step) {
  const double thr = m.options.contact_threshold, target = 0.5 * m.options.contact_threshold;
  const int nb = m.hand.num_links();
  std::fill(c.sliding.begin(), c.sliding.end(), 0);
  for (int b = 0; b < nb; ++b) {
    if (c.bound[b] <= 0.0) continue;
    CachedGap& g = c.obj_gaps[b];
    if (g.valid && (g.lower_bound(c.s) - target) / c.bound[b] >= step) continue;
    Eigen::Vector3d on_hand, on_object;
    const double d = m.distance->object_gap(m, ws, b, on_hand, on_object);
    g = {d, c.s, c.bound[b], true};
    if (d < thr) {
      if (closing_pushes_into(m.hand, ws, b, on_hand, on_object, c.done)) {
        m.hand.stop_from_link(ws.state, b);
        return true;
      }
      // Touching but moving along or away: keep going, in steps no longer than GraspIt!'s autoGrasp
      // step, each checked for overlap after it is taken.
      c.sliding[b] = 1;
      step = std::min(step, std::max(0.5 * d / c.bound[b], kSlideStep));
    } else {
      step = std::min(step, (d - target) / c.bound[b]);
    }
  }
  for (size_t p = 0; p < m.self_pairs.size(); ++p) {
    const auto [a, b] = m.self_pairs[p];
    const double bb = c.bound[a] + c.bound[b];
    if (bb <= 0.0) continue;
    CachedGap& g = c.pair_gaps[p];
    if (g.valid && (g.lower_bound(c.s) - target) / bb >= step) continue;
    const double d = m.distance->pair_gap(m, ws, static_cast<int>(p));
    g = {d, c.s, bb, true};
    if (d < thr) {
      // A link touching another link stops both (GraspIt!).
      m.hand.stop_from_link(ws.state, a);
      m.hand.stop_from_link(ws.state, b);
      return true;
    }
    step = std::min(step, (d - target) / bb);
  }
  return false;
}

// Advances every closing DOF by `step` of the close parameter. A sliding link's step is not covered
// by its distance bound: if one ran into the object the step is halved and retaken; a link that
// cannot move at all is stopped (and the step is 0). Returns the step taken.
double take_step(const TesterModel& m, Workspace& ws, CloseSweep& c, double step) {
  const auto& dof_models = m.hand.dofs();
  const int nd = m.hand.num_dofs(), nb = m.hand.num_links();
  const bool any_sliding = std::find(c.sliding.begin(), c.sliding.end(), 1) != c.sliding.end();
  if (any_sliding) c.before = ws.state;
  for (int halvings = 0;; ++halvings) {
    c.next = ws.state.dofs;
    for (int d = 0; d < nd; ++d)
      if (!c.done[d]) c.next[d] = std::min(dof_models[d].max, c.next[d] + dof_models[d].close_velocity * step);
    m.hand.advance(ws.state, c.next);
    ws.update_poses(m.hand);
    if (!any_sliding) break;
    int overlapping = -1;
    for (int b = 0; b < nb && overlapping < 0; ++b)
      if (c.sliding[b] && !(object_gap(m, ws, b) > 0.0)) overlapping = b;
    if (overlapping < 0) break;
    ws.state = c.before;
    ws.update_poses(m.hand);
    step *= 0.5;
    if (halvings >= 30) {
      m.hand.stop_from_link(ws.state, overlapping);
      return 0.0;
    }
  }
  return step;
}

}  // namespace

bool link_collides_with_object(const TesterModel& m, const Workspace& ws, int b) {
  const auto& col = m.object.collision();
  if (overlap(*m.links[b].bvh, ws.poses[b], *col.bvh, Eigen::Isometry3d::Identity())) return true;
  // No surface crossing: still colliding if one solid lies inside the other.
  const LinkGeometry& g = m.links[b];
  const Eigen::Vector3d v = ws.poses[b] * Eigen::Vector3d(g.vertices.row(0).transpose());
  if ((v - m.object.center()).norm() <= m.object_radius && m.object.contains(v)) return true;
  const Eigen::Vector3d o = m.object.mesh().vertices.row(0).transpose();
  return point_in_link(o, g, ws.poses[b]);
}

GraspResult& finish(const Workspace& ws, GraspStatus status, GraspResult& result) {
  result.status = status;
  result.dofs = ws.state.dofs;
  result.joints = ws.state.joints;
  result.breakaway = ws.state.breakaway;
  result.palm_pose = ws.palm;
  result.distance_queries = ws.queries;
  return result;
}

std::optional<GraspStatus> place(const TesterModel& m, Workspace& ws, GraspResult& result) {
  const TesterOptions& opt = m.options;
  for (;;) {
    bool colliding = false;
    for (int b = 0; b < m.hand.num_links() && !colliding; ++b) colliding = link_collides_with_object(m, ws, b);
    if (!colliding) return std::nullopt;
    result.backoff += opt.backoff_step;
    if (result.backoff > opt.max_backoff + 1e-9) return GraspStatus::StartInCollision;
    ws.palm.translation() -= opt.backoff_step * ws.approach;
    ws.update_poses(m.hand);
  }
}

// Conservative advancement: every point of the hand moves exactly the palm's distance, so a step
// shorter than the smallest gap can never pass through anything.
std::optional<GraspStatus> approach(const TesterModel& m, Workspace& ws, GraspResult& result) {
  const TesterOptions& opt = m.options;
  const double thr = opt.contact_threshold, target = 0.5 * opt.contact_threshold;
  const int nb = m.hand.num_links();
  const Eigen::Vector3d& dir = ws.approach;
  // Past this travel the object's bounding sphere is behind every point of the hand.
  double hand_min = std::numeric_limits<double>::infinity();
  for (int b = 0; b < nb; ++b) {
    const LinkGeometry& g = m.links[b];
    for (Eigen::Index i = 0; i < g.vertices.rows(); ++i)
      hand_min = std::min(hand_min, (ws.poses[b] * Eigen::Vector3d(g.vertices.row(i).transpose())).dot(dir));
  }
  const double max_travel = m.object.center().dot(dir) + m.object_radius - hand_min + thr;
  std::vector<CachedGap> gaps(nb);
  double s = 0.0;
  int iter = 0;
  for (;;) {
    if (++iter > opt.max_iterations) return GraspStatus::StepLimit;
    double step = max_travel - s;
    for (int b = 0; b < nb; ++b) {
      if (gaps[b].valid && gaps[b].lower_bound(s) - step >= target) continue;
      const double d = object_gap(m, ws, b);
      gaps[b] = {d, s, 1.0, true};
      if (d < thr) {
        result.approach_distance = s;
        return std::nullopt;
      }
      step = std::min(step, d - target);
    }
    if (step <= 0.0) {
      result.approach_distance = s;
      return GraspStatus::NoContact;
    }
    s += step;
    ws.palm.translation() = ws.start.translation() - result.backoff * dir + s * dir;
    ws.update_poses(m.hand);
  }
}

// Every finger DOF advances at its velocity along one shared parameter s; with the links' motion
// bounds per unit s (motion_bounds) this is conservative advancement too.
std::optional<GraspStatus> close(const TesterModel& m, Workspace& ws, GraspResult& result) {
  const int nb = m.hand.num_links();
  CloseSweep c;
  c.done.assign(m.hand.num_dofs(), 0);
  c.obj_gaps.resize(nb);
  c.pair_gaps.resize(m.self_pairs.size());
  c.bound.resize(nb);
  c.sliding.assign(nb, 0);
  int iter = 0;
  for (;;) {
    if (++iter > m.options.max_iterations) {
      result.close_iterations = iter;
      return GraspStatus::StepLimit;
    }
    double step;
    if (!closing_room(m.hand, ws, c.done, step)) break;
    motion_bounds(m, ws, c.done, c.bound);
    if (limit_step(m, ws, c, step)) continue;  // the moving set changed: recompute bounds before stepping
    c.s += take_step(m, ws, c, step);
  }
  result.close_iterations = iter;
  return std::nullopt;
}

void collect_contacts(const TesterModel& m, Workspace& ws, GraspResult& result) {
  const double thr = m.options.contact_threshold;
  result.min_gap = std::numeric_limits<double>::infinity();
  ContactCandidates candidates;
  for (int b = 0; b < m.hand.num_links(); ++b) {
    const MeshHit hit = m.distance->contact_hit(m, ws, b);
    const double d = hit.distance;
    result.min_gap = std::min(result.min_gap, d);
    if (d >= thr) continue;
    m.distance->contact_candidates(m, ws, b, hit, thr, candidates);
    std::vector<RawContact> raw;
    find_feature_pairs(m.links[b], ws.poses[b], m.object, candidates, thr, raw);
    // A gap below the threshold but no feature pair found; the nearest pair is then the contact.
    if (raw.empty()) raw.push_back({hit.on_mesh, hit.on_part, d, (hit.on_mesh - m.object.center()).normalized()});
    for (const auto& pc : reduce_contacts(std::move(raw), m.options.merge_distance)) {
      Contact c;
      c.position = pc.position;
      c.normal = pc.normal;
      c.gap = pc.gap;
      c.link = b;
      c.mu = m.mu[b];
      result.contacts.push_back(c);
    }
    result.link_mask |= (std::uint64_t{1} << b);
  }
}

GraspStatus score(const TesterModel& m, GraspResult& result) {
  if (m.options.compute_quality) {
    QualityOptions q;
    q.cone_edges = m.options.cone_edges;
    q.compute_volume = m.options.compute_volume;
    const QualityResult qr = grasp_quality(result.contacts, m.object.center(), m.object.max_radius(), q);
    result.quality = qr.epsilon;
    result.volume = qr.volume;
  }
  // A grasp is one only if a finger holds: with the palm alone in contact the hand closed on air (a mesh
  // far smaller than the hand, e.g. metres read as mm). Its epsilon is 0 either way; the status says why.
  bool finger_touches = false;
  for (int b = 0; b < m.hand.num_links(); ++b)
    finger_touches = finger_touches || (((result.link_mask >> b) & 1U) && m.hand.links()[b].chain >= 0);
  return finger_touches ? GraspStatus::Ok : GraspStatus::NoFingerContact;
}

}  // namespace sqgrasp::detail
