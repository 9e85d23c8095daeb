// HandModel's kinematics and its coupling/breakaway state machine (graspit-facts.md §1.1, §3.5).
// Reading hand files is in hand_file.cpp.
#include "sqgrasp/hand.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

namespace sqgrasp {

namespace {
// GraspIt!'s DOF tolerance: moves and lags smaller than this do not count. In the DOF's own unit:
// 1e-5 rad for the Barrett's, 1e-5 mm for a prismatic jaw's, both far below what the tester
// resolves (its contact threshold is 0.2 mm), so one constant serves both units.
constexpr double kDofEps = 1e-5;

double clamp(double v, double lo, double hi) { return std::min(std::max(v, lo), hi); }

void check_dof_vector(const Eigen::VectorXd& v, int n, const char* name) {
  if (v.size() != n)
    throw std::invalid_argument(std::string(name) + " has " + std::to_string(v.size()) + " values: expected " +
                                std::to_string(n) + " (one per DOF)");
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) + "] = " + std::to_string(v[i]) +
                                  " is not finite");
}
}  // namespace

namespace {
// dh_transform with cos and sin of alpha given (link_poses has them cached per joint).
Eigen::Isometry3d dh_transform_cs(double theta, double d, double a, double ca, double sa) {
  const double ct = std::cos(theta), st = std::sin(theta);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  // Rz(theta) Tz(d) Tx(a) Rx(alpha) multiplied out.
  t.linear() << ct, -st * ca, st * sa,  //
      st, ct * ca, -ct * sa,            //
      0.0, sa, ca;
  t.translation() << a * ct, a * st, d;
  return t;
}
}  // namespace

Eigen::Isometry3d dh_transform(double theta, double d, double a, double alpha) {
  return dh_transform_cs(theta, d, a, std::cos(alpha), std::sin(alpha));
}

Eigen::Isometry3d general_joint_transform(const JointModel& joint, double q) {
  const double m = q + joint.offset;
  Eigen::Isometry3d t = joint.origin;
  switch (joint.type) {
    case JointType::Revolute:
      t.rotate(Eigen::AngleAxisd(m, joint.axis));
      return t;
    case JointType::Prismatic:
      t.translate(m * joint.axis);
      return t;
    case JointType::DH:
      break;
  }
  throw std::invalid_argument("general_joint_transform: joint \"" + joint.name +
                              "\" is a DH joint (its motion is dh_transform)");
}

int HandModel::joint_index(const std::string& name) const {
  for (size_t i = 0; i < joints_.size(); ++i)
    if (joints_[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<std::string> HandModel::joint_names() const {
  std::vector<std::string> names;
  for (const JointModel& j : joints_) names.push_back(j.name);
  return names;
}

bool HandModel::all_joints_dh() const {
  for (const JointModel& j : joints_)
    if (j.type != JointType::DH) return false;
  return true;
}

int HandModel::link_index(const std::string& name) const {
  for (size_t i = 0; i < links_.size(); ++i)
    if (links_[i].name == name) return static_cast<int>(i);
  return -1;
}

int HandModel::dof_index(const std::string& name) const {
  for (size_t i = 0; i < dofs_.size(); ++i)
    if (dofs_[i].name == name) return static_cast<int>(i);
  return -1;
}

bool HandModel::collides(int a, int b) const {
  const int n = num_links();
  if (a < 0 || b < 0 || a >= n || b >= n)
    throw std::invalid_argument("link pair (" + std::to_string(a) + ", " + std::to_string(b) +
                                ") is out of range: allowed 0 <= link < " + std::to_string(n));
  return collide_matrix_[static_cast<size_t>(a) * n + b] != 0;
}

double HandModel::friction(int link, Material object) const {
  if (link < 0 || link >= num_links())
    throw std::invalid_argument("link = " + std::to_string(link) + " is out of range: allowed 0 <= link < " +
                                std::to_string(num_links()));
  return static_friction(links_[link].material, object);
}

HandState HandModel::initial_state(const Eigen::VectorXd& dof_values) const {
  check_dof_vector(dof_values, num_dofs(), "dof_values");
  HandState s;
  s.dofs.resize(num_dofs());
  for (int d = 0; d < num_dofs(); ++d) s.dofs[d] = clamp(dof_values[d], dofs_[d].min, dofs_[d].max);
  s.joints.resize(num_joints());
  for (int j = 0; j < num_joints(); ++j) {
    const JointModel& jm = joints_[j];
    s.joints[j] = clamp(jm.ratio * s.dofs[jm.dof], jm.min, jm.max);
  }
  s.stopped.assign(static_cast<size_t>(num_joints()), 0);
  s.breakaway.assign(static_cast<size_t>(num_joints()), 0);
  return s;
}

namespace {
void check_state(const HandState& s, int dofs, int joints) {
  if (s.dofs.size() != dofs || s.joints.size() != joints || static_cast<int>(s.stopped.size()) != joints ||
      static_cast<int>(s.breakaway.size()) != joints)
    throw std::invalid_argument("state does not belong to this hand: expected " + std::to_string(dofs) + " DOFs and " +
                                std::to_string(joints) + " joints, got " + std::to_string(s.dofs.size()) + " and " +
                                std::to_string(s.joints.size()) + " (make it with initial_state)");
}
}  // namespace

void HandModel::joints_for(const HandState& state, const Eigen::VectorXd& dof_values, Eigen::VectorXd& joints) const {
  check_state(state, num_dofs(), num_joints());
  check_dof_vector(dof_values, num_dofs(), "dof_values");
  joints = state.joints;
  for (int d = 0; d < num_dofs(); ++d) {
    const DofModel& dm = dofs_[d];
    const double target = clamp(dof_values[d], dm.min, dm.max);
    bool any_stopped = false;
    for (int j : dof_joints_[d]) any_stopped = any_stopped || state.stopped[j];
    // A rigid DOF moves all its joints or none (§3.5); any DOF with a stopped joint refuses to open,
    // since opening would pull the touching link off the object it is pressing.
    if (any_stopped && (dm.type == DofType::Rigid || target < state.dofs[d])) continue;
    for (int j : dof_joints_[d]) {
      if (state.stopped[j]) continue;
      const JointModel& jm = joints_[j];
      if (state.breakaway[j] && !(target < state.joints[j] / jm.ratio - kDofEps)) continue;  // still left behind
      joints[j] = clamp(jm.ratio * target, jm.min, jm.max);
    }
  }
}

void HandModel::advance(HandState& state, const Eigen::VectorXd& dof_values) const {
  check_state(state, num_dofs(), num_joints());
  check_dof_vector(dof_values, num_dofs(), "dof_values");
  Eigen::VectorXd target(num_dofs());
  for (int d = 0; d < num_dofs(); ++d) target[d] = clamp(dof_values[d], dofs_[d].min, dofs_[d].max);
  Eigen::VectorXd next;
  joints_for(state, target, next);
  for (int d = 0; d < num_dofs(); ++d) {
    // The DOF moves only if one of its joints did (GraspIt!: "the DOF counts as moving if any of its
    // joints moved"), so a finished finger keeps the DOF value at which it finished.
    bool moved = false;
    for (int j : dof_joints_[d]) moved = moved || next[j] != state.joints[j];
    if (moved || target[d] == state.dofs[d]) state.dofs[d] = target[d];
    for (int j : dof_joints_[d]) state.breakaway[j] = next[j] / joints_[j].ratio < state.dofs[d] - kDofEps ? 1 : 0;
  }
  state.joints = next;
}

void HandModel::stop_from_link(HandState& state, int link) const {
  check_state(state, num_dofs(), num_joints());
  if (link < 0 || link >= num_links())
    throw std::invalid_argument("link = " + std::to_string(link) + " is out of range: allowed 0 <= link < " +
                                std::to_string(num_links()));
  const LinkModel& b = links_[link];
  if (b.chain < 0) return;  // palm contacts stop nothing
  const ChainModel& c = chains_[b.chain];
  for (int j : c.joints) {
    state.stopped[j] = 1;
    if (j == b.joint) break;
  }
}

bool HandModel::dof_can_close(const HandState& state, int dof) const {
  check_state(state, num_dofs(), num_joints());
  if (dof < 0 || dof >= num_dofs())
    throw std::invalid_argument("dof = " + std::to_string(dof) + " is out of range: allowed 0 <= dof < " +
                                std::to_string(num_dofs()));
  const DofModel& dm = dofs_[dof];
  if (!(state.dofs[dof] < dm.max - kDofEps)) return false;
  bool any_free = false;
  for (int j : dof_joints_[dof]) {
    if (state.stopped[j]) {
      if (dm.type == DofType::Rigid) return false;
      continue;
    }
    // A joint left behind in breakaway cannot move while its DOF is above it, so it does not count.
    if (state.breakaway[j]) continue;
    const JointModel& jm = joints_[j];
    const bool at_limit = jm.ratio > 0.0 ? state.joints[j] >= jm.max : state.joints[j] <= jm.min;
    any_free = any_free || !at_limit;
  }
  return any_free;
}

void HandModel::clear_stops(HandState& state) const {
  check_state(state, num_dofs(), num_joints());
  std::fill(state.stopped.begin(), state.stopped.end(), 0);
}

void HandModel::chain_poses(const ChainModel& c, const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                            std::vector<Eigen::Isometry3d>& poses) const {
  // Pose of link i = palm pose * chain base * T_1 ... T_i (§1.1), T_k the joint's DH transform or its
  // general motion; the DH arithmetic is the same whatever the other joints are (bit for bit).
  Eigen::Isometry3d t = palm_pose * c.base;
  for (size_t k = 0; k < c.joints.size(); ++k) {
    const int j = c.joints[k];
    const JointModel& jm = joints_[j];
    if (jm.type == JointType::DH)
      t = t * dh_transform_cs(joints[j] + jm.theta_offset, jm.d, jm.a, alpha_cs_[j].first, alpha_cs_[j].second);
    else
      t = t * general_joint_transform(jm, joints[j]);
    poses[c.links[k]] = t;
  }
}

void HandModel::link_poses(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                           std::vector<Eigen::Isometry3d>& poses) const {
  if (joints.size() != num_joints())
    throw std::invalid_argument("joints has " + std::to_string(joints.size()) + " values: expected " +
                                std::to_string(num_joints()) + " (one per joint)");
  poses.resize(links_.size());
  poses[0] = palm_pose;
  for (const ChainModel& c : chains_) chain_poses(c, palm_pose, joints, poses);
}

void HandModel::update_link_poses(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                                  const Eigen::Isometry3d& previous_palm, const Eigen::VectorXd& previous_joints,
                                  std::vector<Eigen::Isometry3d>& poses) const {
  if (previous_joints.size() != num_joints() || poses.size() != links_.size() ||
      std::memcmp(palm_pose.data(), previous_palm.data(), sizeof(double) * 16) != 0) {
    link_poses(palm_pose, joints, poses);
    return;
  }
  if (joints.size() != num_joints())
    throw std::invalid_argument("joints has " + std::to_string(joints.size()) + " values: expected " +
                                std::to_string(num_joints()) + " (one per joint)");
  // Same palm: a chain whose joint values are all unchanged (bit for bit: -0.0 and 0.0 differ in a
  // sine) would get the very same poses again.
  for (const ChainModel& c : chains_) {
    bool same = true;
    for (int j : c.joints) same = same && std::memcmp(&joints[j], &previous_joints[j], sizeof(double)) == 0;
    if (!same) chain_poses(c, palm_pose, joints, poses);
  }
}

}  // namespace sqgrasp
