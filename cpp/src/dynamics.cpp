#include "sqgrasp/dynamics.hpp"

#include "detail/dynamics_model.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

namespace sqgrasp {

namespace {

constexpr double kPi = 3.14159265358979323846;
// Collision groups: the hand's links touch only the object (the kinematic tester already settled
// the hand's own collisions; link-link contacts in Bullet would only add jitter at the knuckles).
constexpr int kHandGroup = 1;
constexpr int kObjectGroup = 2;

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void require(bool ok, const char* name, double value, const char* allowed) {
  if (!ok) throw std::invalid_argument(std::string(name) + " = " + num(value) + " is out of range: allowed " + allowed);
}

}  // namespace

const char* protocol_name(DynamicsProtocol p) {
  switch (p) {
    case DynamicsProtocol::SixAxis:
      return "six_axis";
    case DynamicsProtocol::Lift:
      return "lift";
    case DynamicsProtocol::Shake:
      return "shake";
  }
  return "unknown";
}

DynamicsProtocol protocol_from_name(const std::string& name) {
  if (name == "six_axis") return DynamicsProtocol::SixAxis;
  if (name == "lift") return DynamicsProtocol::Lift;
  if (name == "shake") return DynamicsProtocol::Shake;
  throw std::invalid_argument("protocol = '" + name + "' is not a protocol: allowed six_axis, lift, shake");
}

double lift_duration(const DynamicsOptions& o) {
  const double a = o.lift_acceleration, h = o.lift_height;
  const double ramp = o.lift_speed / a;                     // s to reach the speed
  if (a * ramp * ramp >= h) return 2.0 * std::sqrt(h / a);  // triangular: the speed is never reached
  return 2.0 * ramp + (h - a * ramp * ramp) / o.lift_speed;
}

double lift_offset(const DynamicsOptions& o, double t) {
  const double a = o.lift_acceleration, h = o.lift_height, total = lift_duration(o);
  if (t <= 0.0) return 0.0;
  if (t >= total) return h;
  const double ramp = std::min(o.lift_speed / a, 0.5 * total);
  const double v = a * ramp;  // the top speed
  if (t < ramp) return 0.5 * a * t * t;
  if (t > total - ramp) return h - 0.5 * a * (total - t) * (total - t);
  return 0.5 * a * ramp * ramp + v * (t - ramp);
}

double shake_duration(const DynamicsOptions& o) { return o.shake_cycles / o.shake_frequency; }

double shake_profile(const DynamicsOptions& o, double s) {
  if (s <= 0.0 || s >= shake_duration(o)) return 0.0;
  const double x = std::sin(kPi * o.shake_frequency * s);
  return x * x;
}

const char* outcome_name(DynamicOutcome o) {
  switch (o) {
    case DynamicOutcome::Held:
      return "held";
    case DynamicOutcome::Slipped:
      return "slipped";
    case DynamicOutcome::LostContact:
      return "lost_contact";
    case DynamicOutcome::UnstableStart:
      return "unstable_start";
    case DynamicOutcome::NotRun:
      return "not_run";
  }
  return "unknown";
}

const std::vector<Eigen::Vector3d>& six_axis_directions() {
  static const std::vector<Eigen::Vector3d> d{Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitX(),
                                              Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitY(),
                                              Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ()};
  return d;
}

void validate(const DynamicsOptions& o) {
  if (o.protocol != DynamicsProtocol::SixAxis && o.protocol != DynamicsProtocol::Lift &&
      o.protocol != DynamicsProtocol::Shake)
    throw std::invalid_argument("protocol = " + std::to_string(static_cast<int>(o.protocol)) +
                                " is not a protocol: allowed six_axis, lift, shake");
  auto fin = [](double v) { return std::isfinite(v); };
  require(fin(o.density) && o.density > 0, "density", o.density, "> 0 kg/m^3");
  require(fin(o.hand_density) && o.hand_density > 0, "hand_density", o.hand_density, "> 0 kg/m^3");
  require(fin(o.finger_torque) && o.finger_torque >= 0, "finger_torque", o.finger_torque, ">= 0 N mm");
  require(fin(o.finger_speed) && o.finger_speed > 0 && o.finger_speed <= 100, "finger_speed", o.finger_speed,
          "0 < finger_speed <= 100 rad/s");
  require(fin(o.finger_force) && o.finger_force >= 0, "finger_force", o.finger_force, ">= 0 N");
  require(fin(o.finger_linear_speed) && o.finger_linear_speed > 0 && o.finger_linear_speed <= 10000,
          "finger_linear_speed", o.finger_linear_speed, "0 < finger_linear_speed <= 10000 mm/s");
  require(fin(o.time_step) && o.time_step > 0 && o.time_step <= 0.1, "time_step", o.time_step,
          "0 < time_step <= 0.1 s");
  require(o.solver_iterations >= 1 && o.solver_iterations <= 10000, "solver_iterations", o.solver_iterations,
          "1 to 10000");
  require(fin(o.settle_time) && o.settle_time >= 0 && o.settle_time <= 100, "settle_time", o.settle_time, "0 to 100 s");
  require(fin(o.phase_time) && o.phase_time >= 0 && o.phase_time <= 100, "phase_time", o.phase_time, "0 to 100 s");
  require(fin(o.rest_time) && o.rest_time >= 0 && o.rest_time <= 100, "rest_time", o.rest_time, "0 to 100 s");
  require(fin(o.rest_speed) && o.rest_speed > 0, "rest_speed", o.rest_speed, "> 0 mm/s");
  require(fin(o.rest_spin) && o.rest_spin > 0, "rest_spin", o.rest_spin, "> 0 rad/s");
  require(fin(o.gravity) && o.gravity >= 0, "gravity", o.gravity, ">= 0 m/s^2");
  require(fin(o.max_displacement) && o.max_displacement > 0, "max_displacement", o.max_displacement, "> 0 mm");
  require(fin(o.max_rotation) && o.max_rotation > 0 && o.max_rotation <= kPi, "max_rotation", o.max_rotation,
          "0 < max_rotation <= pi rad");
  require(fin(o.settle_displacement) && o.settle_displacement > 0, "settle_displacement", o.settle_displacement,
          "> 0 mm");
  require(fin(o.settle_rotation) && o.settle_rotation > 0 && o.settle_rotation <= kPi, "settle_rotation",
          o.settle_rotation, "0 < settle_rotation <= pi rad");
  require(fin(o.friction_scale) && o.friction_scale >= 0, "friction_scale", o.friction_scale, ">= 0");
  require(fin(o.contact_distance) && o.contact_distance > 0, "contact_distance", o.contact_distance, "> 0 mm");
  require(fin(o.margin) && o.margin >= 0 && o.margin <= 10, "margin", o.margin, "0 to 10 mm");
  require(fin(o.convex_tolerance) && o.convex_tolerance >= 0, "convex_tolerance", o.convex_tolerance, ">= 0 mm");
  require(fin(o.lift_height) && o.lift_height > 0 && o.lift_height <= 10000, "lift_height", o.lift_height,
          "0 < lift_height <= 10000 mm");
  require(fin(o.lift_speed) && o.lift_speed > 0, "lift_speed", o.lift_speed, "> 0 mm/s");
  require(fin(o.lift_acceleration) && o.lift_acceleration > 0, "lift_acceleration", o.lift_acceleration, "> 0 mm/s^2");
  require(fin(o.hold_time) && o.hold_time >= 0 && o.hold_time <= 100, "hold_time", o.hold_time, "0 to 100 s");
  require(fin(o.link_mass_ratio) && o.link_mass_ratio >= 0 && o.link_mass_ratio <= 1000, "link_mass_ratio",
          o.link_mass_ratio, "0 to 1000");
  require(fin(o.shake_amplitude) && o.shake_amplitude >= 0 && o.shake_amplitude <= 1000, "shake_amplitude",
          o.shake_amplitude, "0 to 1000 mm");
  require(fin(o.shake_angle) && o.shake_angle >= 0 && o.shake_angle <= kPi / 2, "shake_angle", o.shake_angle,
          "0 to pi/2 rad");
  require(fin(o.shake_frequency) && o.shake_frequency > 0 && o.shake_frequency <= 100, "shake_frequency",
          o.shake_frequency, "0 < shake_frequency <= 100 Hz");
  require(o.shake_cycles >= 0 && o.shake_cycles <= 1000, "shake_cycles", o.shake_cycles, "0 to 1000");
}

DynamicValidator::DynamicValidator(const GraspTester& tester, DynamicsOptions options)
    : DynamicValidator(std::make_shared<const HandModel>(tester.hand()), tester.object_ptr(), tester.link_friction(),
                       options) {}

DynamicValidator::DynamicValidator(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
                                   std::vector<double> link_friction, DynamicsOptions options)
    : hand_(std::move(hand)), object_(std::move(object)), options_(options) {
  if (!hand_) throw std::invalid_argument("hand must be a HandModel, got null");
  if (!object_) throw std::invalid_argument("object must be a GraspObject, got null");
  // A closing DOF that turns some joints forward and others back (a URDF mimic joint of ratio -1 that
  // keeps a pad parallel: the Robotiq 2F-85's four-bar) is a closed linkage cut open into a tree. Bullet
  // would simulate the open tree, whose pads do not squeeze as the real linkage's do: refused rather
  // than a verdict about another mechanism.
  for (const JointModel& a : hand_->joints())
    for (const JointModel& b : hand_->joints())
      if (a.dof == b.dof && a.ratio > 0 && b.ratio < 0 && hand_->dofs()[a.dof].close_velocity > 0)
        throw std::invalid_argument(
            "dynamic validation cannot simulate hand \"" + hand_->name() + "\": its DOF \"" +
            hand_->dofs()[a.dof].name + "\" drives joint \"" + a.name + "\" forward and joint \"" + b.name +
            "\" back (ratio " + num(b.ratio) +
            "), a closed linkage (e.g. a parallel-pad four-bar) cut open into a tree; allowed: hands whose closing "
            "DOFs drive every joint the same way");
  sqgrasp::validate(options_);  // the free function, not the member
  const int nl = hand_->num_links();
  if (static_cast<int>(link_friction.size()) != nl)
    throw std::invalid_argument("link_friction has " + std::to_string(link_friction.size()) + " values: expected " +
                                std::to_string(nl) + " (one per hand link)");
  auto m = std::make_unique<detail::DynamicsModel>();
  m->object = detail::prepare_solid(object_->mesh(), options_.density, options_.margin, options_.convex_tolerance);
  m->links.resize(nl);
  m->moving.assign(nl, 0);
  m->parent.assign(nl, -1);
  m->close_sign.assign(nl, 1.0);
  m->friction.resize(nl);
  for (int i = 0; i < nl; ++i) {
    const LinkModel& l = hand_->links()[i];
    m->links[i] = detail::prepare_convex_parts(l.parts, l.mesh, options_.hand_density, options_.margin);
    require(std::isfinite(link_friction[i]) && link_friction[i] >= 0, "link_friction", link_friction[i], ">= 0");
    m->friction[i] = link_friction[i] * options_.friction_scale;
  }
  for (const ChainModel& c : hand_->chains()) {
    for (size_t k = 0; k < c.joints.size(); ++k) {
      const int link = c.links[k];
      const JointModel& jm = hand_->joints()[c.joints[k]];
      m->parent[link] = k == 0 ? 0 : c.links[k - 1];
      // A joint moves when its DOF closes (the fingers); a DOF that holds while closing (the
      // Barrett's spread, close_velocity 0) keeps its links fixed where the tester left them, as
      // the real hand's non-backdrivable spread does. A link after a moving one moves too.
      const bool closes = hand_->dofs()[jm.dof].close_velocity > 0;
      m->moving[link] = closes || m->moving[m->parent[link]];
      // non_backdrivable: the joints before a chain's last hold where the tester stopped them, so their
      // links are rigid with the palm: fixed bodies (exact, and free), not dynamic bodies on locked
      // hinges, which Bullet's iterative solver holds only approximately and at a cost every step.
      if (options_.non_backdrivable && k + 1 < c.joints.size()) m->moving[link] = 0;
      m->close_sign[link] = jm.ratio * hand_->dofs()[jm.dof].close_velocity >= 0 ? 1.0 : -1.0;
    }
  }
  // A closing DOF that drives moving joints in several chains is one motor behind a linkage (a parallel
  // gripper's jaws, a URDF mimic joint on another finger), which keeps those joints' motions in their
  // ratios: each joint still has its force-limited motor, and a coupling constraint holds them
  // together. Independent motors alone let a load toward one jaw push the pair sideways until that jaw
  // hit its open limit: every parallel-jaw grasp loaded along its closing axis then slipped. (Coupled
  // only where the joints' parents are fixed, as they are with non_backdrivable.)
  std::vector<std::vector<int>> by_dof(static_cast<size_t>(hand_->num_dofs()));
  for (int i = 1; i < nl; ++i) {
    const JointModel& jm = hand_->joints()[hand_->links()[i].joint];
    if (m->moving[i] && !m->moving[m->parent[i]] && hand_->dofs()[jm.dof].close_velocity > 0)
      by_dof[static_cast<size_t>(jm.dof)].push_back(i);
  }
  for (std::vector<int>& links : by_dof) {
    std::vector<int> chains;
    for (int i : links) chains.push_back(hand_->links()[i].chain);
    std::sort(chains.begin(), chains.end());
    if (std::unique(chains.begin(), chains.end()) - chains.begin() > 1) m->linkages.push_back(links);
  }
  // The drive's reflected inertia (and the mass ratio the solver needs): see the header's file comment.
  const double floor_mass = options_.link_mass_ratio * m->object.mass;
  for (int i = 0; i < nl; ++i) {
    detail::PreparedBody& b = m->links[i];
    if (m->moving[i] && b.mass > 0 && b.mass < floor_mass) {
      const double scale = floor_mass / b.mass;
      b.mass = floor_mass;
      b.inertia *= scale;
    }
  }
  model_ = std::move(m);
}

DynamicValidator::~DynamicValidator() = default;

double DynamicValidator::object_mass() const { return model_->object.mass; }
bool DynamicValidator::object_is_convex() const { return model_->object.convex; }

DynamicsResult DynamicValidator::validate(const GraspResult& result) const {
  if (result.status != GraspStatus::Ok) {
    DynamicsResult r;
    r.mass = model_->object.mass;
    return r;
  }
  return validate(result.palm_pose, result.joints);
}

namespace {

// The object's pose relative to the palm, now (the palm moves in "lift"), and the thresholds' tests.
struct Tracker {
  const detail::BulletWorld& world;
  int obj, palm;
  double dt;
  int every = 0;                                       // record every this many steps (0: no trajectory)
  std::vector<TrajectoryPoint>* trajectory = nullptr;  // where to record
  // After each step: a point when a trajectory is kept and the step count is a multiple of `every`;
  // `last` records the final state unless it was just recorded.
  void record(const DynamicsResult& res, bool last = false) const {
    if (!trajectory || (!last && res.steps % every != 0)) return;
    const double time = res.steps * dt;
    if (last && !trajectory->empty() && trajectory->back().time == time) return;
    trajectory->push_back({time, std::max(res.phase, 0), relative()});
  }
  Eigen::Isometry3d relative() const { return Eigen::Isometry3d(world.pose(palm).inverse() * world.pose(obj)); }
  Eigen::Vector3d com() const { return world.pose(palm).inverse() * world.center_of_mass(obj); }
  static double turn(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return Eigen::AngleAxisd(Eigen::Matrix3d(a.linear().transpose() * b.linear())).angle();
  }
};

// Counts the steps in a row at which every dynamic body is at rest (DynamicsOptions::rest_time); asked
// before each step, so a phase ends when the last `need` steps all ended at rest.
class RestWatch {
 public:
  /// `enabled` false: never done (a phase whose load changes runs in full).
  RestWatch(const DynamicsOptions& o, bool enabled)
      : need_(enabled && o.rest_time > 0 ? static_cast<int>(std::ceil(o.rest_time / o.time_step - 1e-9)) : 0),
        speed_(o.rest_speed),
        spin_(o.rest_spin) {}
  bool done(const detail::BulletWorld& world) {
    if (need_ == 0 || !started_) return started_ = true, false;  // the phase's first step always runs
    run_ = world.at_rest(speed_, spin_) ? run_ + 1 : 0;
    return run_ >= need_;
  }

 private:
  int need_;
  double speed_, spin_;
  int run_ = 0;
  bool started_ = false;
};

// The frame whose +z is a joint's axis (a hinge turns about it, a slider travels along it) at the joint,
// from the frame before it (the previous link's, or palm x chain base): a DH joint turns about that
// frame's z; a general one's axis is `axis` in the frame before x origin.
Eigen::Isometry3d joint_axis_frame(const JointModel& jm, const Eigen::Isometry3d& before) {
  if (jm.type == JointType::DH) return before;
  Eigen::Isometry3d f = before * jm.origin;
  f.linear() = f.linear() * Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), jm.axis).toRotationMatrix();
  return f;
}

// Settle: squeeze with no load. False when the run ended there (unstable start or lost contact).
bool settle(detail::BulletWorld& world, const Tracker& t, const DynamicsOptions& o, DynamicsResult& res) {
  const Eigen::Isometry3d start = t.relative();
  const Eigen::Vector3d start_com = t.com();
  const int steps = static_cast<int>(std::lround(o.settle_time / o.time_step));
  res.phase = 0;
  RestWatch rest(o, true);
  for (int s = 0; s < steps && !rest.done(world); ++s) {
    world.step();
    ++res.steps;
    t.record(res);
    res.settle_displacement = (t.com() - start_com).norm();
    res.settle_rotation = Tracker::turn(start, t.relative());
    if (res.settle_displacement > o.settle_displacement || res.settle_rotation > o.settle_rotation) {
      res.outcome = DynamicOutcome::UnstableStart;
      res.displacement = res.settle_displacement;
      res.rotation = res.settle_rotation;
      return false;
    }
  }
  if (!world.touching(t.obj, o.contact_distance)) {
    res.outcome = DynamicOutcome::LostContact;
    return false;
  }
  return true;
}

// One load phase of `steps` steps: `before_step(s)` applies its load or motion. False when it ended the run.
// `constant`: the load does not change within the phase, so it may end at rest (RestWatch).
template <class BeforeStep>
bool load_phase(detail::BulletWorld& world, const Tracker& t, const DynamicsOptions& o, int phase, int steps,
                bool constant, const Eigen::Isometry3d& settled, const Eigen::Vector3d& settled_com,
                DynamicsResult& res, BeforeStep before_step) {
  res.phase = phase;
  RestWatch rest(o, constant);
  for (int s = 0; s < steps && !rest.done(world); ++s) {
    before_step(s);
    world.step();
    ++res.steps;
    t.record(res);
    res.displacement = (t.com() - settled_com).norm();
    res.rotation = Tracker::turn(settled, t.relative());
    if (res.displacement > o.max_displacement || res.rotation > o.max_rotation) {
      res.outcome = DynamicOutcome::Slipped;
      return false;
    }
  }
  if (!world.touching(t.obj, o.contact_distance)) {
    res.outcome = DynamicOutcome::LostContact;
    return false;
  }
  return true;
}

}  // namespace

DynamicsResult DynamicValidator::validate(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints) const {
  return run(palm_pose, joints, 0, nullptr);
}

DynamicsResult DynamicValidator::validate(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                                          int record_every, std::vector<TrajectoryPoint>& trajectory) const {
  if (record_every < 1)
    throw std::invalid_argument("record_every = " + std::to_string(record_every) +
                                " is out of range: allowed >= 1 (steps)");
  trajectory.clear();
  return run(palm_pose, joints, record_every, &trajectory);
}

DynamicsResult DynamicValidator::run(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                                     int record_every, std::vector<TrajectoryPoint>* trajectory) const {
  const HandModel& hand = *hand_;
  const detail::DynamicsModel& m = *model_;
  const DynamicsOptions& o = options_;
  if (joints.size() != hand.num_joints())
    throw std::invalid_argument("joints has " + std::to_string(joints.size()) + " values: expected " +
                                std::to_string(hand.num_joints()) + " (one per joint)");
  if (!joints.allFinite() || !palm_pose.matrix().allFinite())
    throw std::invalid_argument("palm_pose and joints must be finite");

  DynamicsResult res;
  res.mass = m.object.mass;
  const bool lift = o.protocol == DynamicsProtocol::Lift || o.protocol == DynamicsProtocol::Shake;
  detail::BulletWorld world(o.time_step, o.solver_iterations);
  // The world is the object's frame: the object starts at the identity, as the tester left it.
  const int obj = world.add_body(m.object, Eigen::Isometry3d::Identity(), true, 1.0, kObjectGroup, kHandGroup);
  std::vector<Eigen::Isometry3d> poses;
  hand.link_poses(palm_pose, joints, poses);
  std::vector<int> body(hand.num_links());
  // In "lift" the links fixed to the palm are kinematic: they move with it, and push with its speed.
  for (int i = 0; i < hand.num_links(); ++i)
    body[i] = world.add_body(m.links[i], poses[i], m.moving[i] != 0, m.friction[i], kHandGroup, kObjectGroup,
                             lift && !m.moving[i]);

  // The Barrett's drive: one motor per finger through a worm gear (not backdrivable) and a breakaway
  // clutch that, once the proximal link is stopped, turns only the distal joint. So with
  // non_backdrivable (the default) the joints of a chain before its last hold where the tester stopped
  // them (their links fixed, above), and the last is driven by a velocity motor: it closes at
  // finger_speed until it presses with finger_torque, and squeezes with that torque from then on
  // (without non_backdrivable every moving joint has such a motor).
  // A velocity motor rather than a bare torque: a 0.08 kg distal link under 2 N m reaches ~25 rad/s in
  // one 2 ms step and kicks the object (measured: every sphere grasp ejected in the settle); a real
  // finger's speed is limited by its motor and gear in the same way.
  const double torque = o.finger_torque * 1e-3;  // N mm -> N m
  std::vector<detail::BulletWorld::JointRef> joint_of(hand.num_links());
  for (const ChainModel& c : hand.chains()) {
    Eigen::Isometry3d before = palm_pose * c.base;  // the frame the joint turns about (its +z)
    for (size_t k = 0; k < c.joints.size(); ++k) {
      const int link = c.links[k];
      if (m.moving[link]) {
        const JointModel& jm = hand.joints()[c.joints[k]];
        const double q = joints[c.joints[k]];
        // Turning about (or travelling along) the axis by dq changes q by dq: the model's limits on q.
        const double lo = std::min(0.0, jm.min - q), hi = std::max(0.0, jm.max - q);
        const double sign = m.close_sign[link];
        const Eigen::Isometry3d axis = joint_axis_frame(jm, before);
        if (jm.type == JointType::Prismatic) {
          const int s = world.add_slider(body[m.parent[link]], body[link], axis, lo, hi);
          world.set_slider_motor(s, sign * o.finger_linear_speed, o.finger_force);
          joint_of[link] = {true, s, jm.ratio};
        } else {
          const int h = world.add_hinge(body[m.parent[link]], body[link], axis, lo, hi);
          world.set_hinge_motor(h, sign * o.finger_speed, torque);
          joint_of[link] = {false, h, jm.ratio};
        }
      }
      before = poses[link];
    }
  }
  for (const std::vector<int>& links : m.linkages)
    for (size_t i = 1; i < links.size(); ++i) world.couple(joint_of[links[0]], joint_of[links[i]]);
  const Tracker t{world, obj, body[0], o.time_step, record_every, trajectory};
  if (trajectory) trajectory->push_back({0.0, 0, t.relative()});
  // The protocol; every way out of it ends here, where a trajectory gets its final state.
  [&] {
    if (!settle(world, t, o, res)) return;
    const Eigen::Isometry3d settled = t.relative();
    const Eigen::Vector3d settled_com = t.com();
    if (lift) {
      // Gravity from here on (in the settle the object rests as on a table), and the palm goes up. The
      // links' weight is the drives' to carry (they are heavy for the solver's sake, not the load's).
      world.set_gravity(-o.gravity * Eigen::Vector3d::UnitZ());
      std::vector<std::pair<int, Eigen::Isometry3d>> carried;  // the kinematic links and their start poses
      for (int i = 0; i < hand.num_links(); ++i) {
        if (m.moving[i])
          world.set_body_gravity(body[i], Eigen::Vector3d::Zero());
        else
          carried.emplace_back(body[i], world.pose(body[i]));
      }
      auto move_by = [&](const Eigen::Isometry3d& motion) {
        for (const auto& [b, start] : carried) world.set_pose(b, motion * start);
      };
      auto raise_to = [&](double z) { move_by(Eigen::Isometry3d(Eigen::Translation3d(0, 0, z))); };
      const int climb = static_cast<int>(std::ceil(lift_duration(o) / o.time_step - 1e-9));
      auto climbing = [&](int s) { raise_to(lift_offset(o, (s + 1) * o.time_step)); };
      if (!load_phase(world, t, o, 1, climb, false, settled, settled_com, res, climbing)) return;
      const int hold = static_cast<int>(std::lround(o.hold_time / o.time_step));
      auto holding = [&](int) { raise_to(o.lift_height); };
      if (!load_phase(world, t, o, 2, hold, true, settled, settled_com, res, holding)) return;
      if (o.protocol == DynamicsProtocol::Shake) {
        const int shake = static_cast<int>(std::ceil(shake_duration(o) / o.time_step - 1e-9));
        auto shaking = [&](int s) {
          raise_to(o.lift_height + o.shake_amplitude * shake_profile(o, (s + 1) * o.time_step));
        };
        if (!load_phase(world, t, o, 3, shake, false, settled, settled_com, res, shaking)) return;
        // The twist turns about the world x axis through where the object's centre was at the top.
        const Eigen::Vector3d centre = world.center_of_mass(obj);
        auto twisting = [&](int s) {
          const double a = o.shake_angle * shake_profile(o, (s + 1) * o.time_step);
          move_by(Eigen::Translation3d(centre) * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()) *
                  Eigen::Translation3d(-centre) * Eigen::Translation3d(0, 0, o.lift_height));
        };
        if (!load_phase(world, t, o, 4, shake, false, settled, settled_com, res, twisting)) return;
      }
      res.outcome = DynamicOutcome::Held;
      return;
    }
    const int phase_steps = static_cast<int>(std::lround(o.phase_time / o.time_step));
    const double weight = m.object.mass * o.gravity;  // N
    const auto& dirs = six_axis_directions();
    for (int p = 0; p < static_cast<int>(dirs.size()); ++p) {
      auto load = [&](int) { world.apply_force(obj, weight * dirs[p]); };
      if (!load_phase(world, t, o, p + 1, phase_steps, true, settled, settled_com, res, load)) return;
    }
    res.outcome = DynamicOutcome::Held;
  }();
  t.record(res, true);
  return res;
}

std::vector<DynamicsResult> DynamicValidator::validate_many(const std::vector<Eigen::Isometry3d>& palm_poses,
                                                            const std::vector<Eigen::VectorXd>& joints,
                                                            const std::vector<char>& ok, int threads) const {
  if (joints.size() != palm_poses.size() || ok.size() != palm_poses.size())
    throw std::invalid_argument("palm_poses, joints and ok must have the same length");
  const int n = static_cast<int>(palm_poses.size());
  std::vector<DynamicsResult> out(n);
  int nt = threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency());
  nt = std::max(1, std::min(nt, n));
  std::atomic<int> next{0};
  auto work = [&]() {
    for (int i = next++; i < n; i = next++) {
      out[i].mass = model_->object.mass;
      if (!ok[i]) continue;
      try {
        out[i] = validate(palm_poses[i], joints[i]);
      } catch (const std::exception&) {
        out[i] = DynamicsResult{};
        out[i].mass = model_->object.mass;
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
