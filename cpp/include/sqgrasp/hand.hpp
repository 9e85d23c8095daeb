/// \file hand.hpp
/// \brief A serial-chain robot hand read from a hand file: kinematics, DOF coupling, breakaway,
/// link geometry, materials and self-collision rules. Nothing here is Barrett-specific.
///
/// Model/state split (Pinocchio's Model/Data): HandModel is immutable after loading and shared
/// read-only by any number of threads; HandState is the small per-grasp mutable part.
#pragma once

#include "sqgrasp/materials.hpp"
#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <utility>
#include <vector>

namespace sqgrasp {

struct HandDescription;  // hand_builder.hpp
namespace detail {
class HandBuilder;  // hand_builder.cpp: the steps of HandModel::build
}

enum class DofType { Rigid, Breakaway };

/// The unit of a DOF's value, limits and close_velocity (per unit of the close parameter): a motor
/// turning a revolute joint is in rad, one sliding a prismatic jaw in mm. The 1e-5 tolerance of the
/// coupling and breakaway rules is in the DOF's own unit (1e-5 rad or 1e-5 mm, both far below what
/// the tester resolves).
enum class DofUnit { Rad, Mm };

/// How a joint moves its link (JointModel).
enum class JointType {
  DH,         ///< revolute, standard DH parameters (the Barrett's joints; hand files' joints without "type")
  Revolute,   ///< general (URDF-style): origin * rotation about `axis` by the motion value, rad
  Prismatic,  ///< general (URDF-style): origin * translation along `axis` by the motion value, mm
};

/// \brief A motor: drives one or more joints through coupling ratios.
struct DofModel {
  std::string name;
  DofType type = DofType::Rigid;
  DofUnit unit = DofUnit::Rad;
  double min = 0.0, max = 0.0;  ///< rad or mm (unit); the tightest of the file's DOF limits and joint limits / ratio
  /// Closing speed relative to the other DOFs (GraspIt!'s defaultVelocity): the fingers 1, the spread
  /// 0 (held while closing). In the DOF's unit per unit of the tester's close parameter.
  double close_velocity = 0.0;
};

/// \brief A joint: q = ratio * (DOF value), limited to [min, max], moves the link after it.
/// - DH (the Barrett's): link frame = frame before * Rz(q + theta_offset) Tz(d) Tx(a) Rx(alpha).
/// - Revolute / Prismatic (URDF-style): with the motion value m = q + offset, link frame = frame before
///   * origin * Rot(axis, m) (m rad), or * Trans(m * axis) (m mm). The frame before is the previous
///   link's frame in the chain, or palm * chain base for the first joint.
/// q is in the joint's unit (rad for DH and revolute, mm for prismatic); ratio maps the DOF's unit onto it.
struct JointModel {
  std::string name;  ///< unique among the hand's joints ("<chain>_joint<k>", k from 1, when the file has none)
  JointType type = JointType::DH;
  int dof = 0;
  double ratio = 1.0;
  double theta_offset = 0.0, d = 0.0, a = 0.0, alpha = 0.0;  ///< DH only: rad and mm
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  ///< general only: frame before -> joint frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();           ///< general only: unit, in the joint frame
  double offset = 0.0;                                       ///< general only: m = q + offset (rad or mm)
  double min = 0.0, max = 0.0;                               ///< limits of q: rad, or mm for prismatic
  int chain = 0;                                             ///< chain it belongs to
};

/// \brief A rigid link of the hand: the palm (chain -1) or the link after one joint of a chain.
struct LinkModel {
  std::string name;  ///< e.g. "palm", "finger1_proximal"
  int chain = -1;    ///< -1 for the palm
  int joint = -1;    ///< index into HandModel::joints of the joint this link follows (-1 for the palm)
  Material material = Material::Plastic;
  /// Closed, outward, convex pieces in the link frame (for a finger link: origin at its distal joint, the
  /// link along -x). Convex pieces let the tester use exact convex distance queries, which see a
  /// part as the hull of its vertices: HandModel::build refuses a part that is not its own hull.
  std::vector<TriangleMesh> parts;
  TriangleMesh mesh;  ///< all parts in one mesh (the union the user sees and the collision checks use)
};
/// The name before sqgrasp settled on "link" (URDF's word) for a hand's rigid parts; kept one release.
using BodyModel [[deprecated("use LinkModel")]] = LinkModel;

/// \brief A kinematic chain (finger): a base transform in the palm frame and its joints in order.
struct ChainModel {
  std::string name;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  std::vector<int> joints;  ///< indices into HandModel::joints, from the base outward
  std::vector<int> links;   ///< link after each joint (same length as joints)
};

/// \brief Per-grasp mutable kinematic state.
struct HandState {
  Eigen::VectorXd dofs;         ///< DOF values, rad or mm (DofModel::unit)
  Eigen::VectorXd joints;       ///< joint values q, rad or mm (prismatic), without offsets
  std::vector<char> stopped;    ///< per joint: stopped in the closing (positive) direction
  std::vector<char> breakaway;  ///< per joint: left behind by its still-moving DOF
};

class HandModel {
 public:
  /// \brief The one builder (hand_builder.hpp): checks a description and makes the model's invariants
  /// (DOF -> joint table, tightest DOF limits, collision matrix and pairs, cached trigonometry, merged
  /// meshes). Every reader (the JSON one here, a URDF one later) fills a HandDescription and calls it.
  /// \throws std::invalid_argument naming the field as a hand file would ("chains[0].joints[1].dof: ..."):
  /// empty or repeated names, a DOF that no joint follows or that a joint names but does not exist, a
  /// zero ratio, min > max, a DOF with no range left, a zero approach direction, a non-rigid base or
  /// joint origin, a zero or non-finite joint axis, a repeated joint name (defaults included), a
  /// part that is not closed, outward and convex (naming the link and the part), unknown or repeated
  /// self-collision pairs.
  static HandModel build(const HandDescription& description);
  /// \brief Reads a hand file (JSON). Geometry is generated from the primitives it lists.
  /// \throws std::invalid_argument naming the field on a missing field, a wrong type, a DOF that no
  /// joint follows, min > max, an unknown material, ...
  static HandModel load(const std::string& path);
  /// \brief Same, from the file's text: build(hand_description_from_json_text(text, source)), every
  /// error ending in " (in <source>)".
  static HandModel from_json_text(const std::string& text, const std::string& source = "<string>");
  /// Environment variable naming a folder of hand files that is searched before anything shipped.
  static constexpr const char* kHandsDirEnv = "SQGRASP_HANDS_DIR";
  /// source() of the Barrett hand compiled into the library.
  static constexpr const char* kEmbeddedBarrettSource = "<embedded barrett.json>";
  /// \brief The Barrett hand shipped with sqgrasp: `$SQGRASP_HANDS_DIR/barrett.json` when that file
  /// exists, else the copy of python/sqgrasp/data/hands/barrett.json compiled into the library (so it
  /// never depends on the source tree or an install location; source() says which was used).
  /// \throws std::invalid_argument when the override file exists but is not a valid hand file.
  static HandModel barrett();
  /// \brief The folder of hand files to offer users: `$SQGRASP_HANDS_DIR` when it is a folder, else
  /// the installed `share/sqgrasp/hands`, found relative to the library binary itself (so it follows a
  /// moved prefix). \throws std::runtime_error naming both places when neither exists (a build tree).
  static std::string default_hands_dir();

  const std::string& name() const { return name_; }
  const std::vector<DofModel>& dofs() const { return dofs_; }
  const std::vector<JointModel>& joints() const { return joints_; }
  const std::vector<LinkModel>& links() const { return links_; }  ///< link 0 is the palm
  const std::vector<ChainModel>& chains() const { return chains_; }
  /// Approach direction in the palm frame (unit; the Barrett: +z, from the palm face centre).
  const Eigen::Vector3d& approach_direction() const { return approach_; }
  /// Where the approach starts, in the palm frame (mm; the Barrett: the palm face centre).
  const Eigen::Vector3d& approach_point() const { return approach_point_; }
  /// Where the model was read from (a path, or the `source` given to from_json_text).
  const std::string& source() const { return source_; }
  /// Index of the link / DOF with that name, or -1.
  int link_index(const std::string& name) const;
  int dof_index(const std::string& name) const;
  int joint_index(const std::string& name) const;
  /// Joint names in joints() order.
  std::vector<std::string> joint_names() const;
  /// True when every joint is a DH one (what the dynamic validator supports so far).
  bool all_joints_dh() const;
  /// Indices into joints() of the joints DOF `dof` drives.
  const std::vector<int>& dof_joints(int dof) const { return dof_joints_.at(static_cast<size_t>(dof)); }
  /// Static friction between link `link` and an object of material `object` (friction table, §2).
  double friction(int link, Material object) const;
  /// Pairs of links (i < j) whose collisions count; all other pairs are ignored.
  const std::vector<std::pair<int, int>>& self_collision_pairs() const { return self_pairs_; }
  bool collides(int link_a, int link_b) const;

  int num_dofs() const { return static_cast<int>(dofs_.size()); }
  int num_joints() const { return static_cast<int>(joints_.size()); }
  int num_links() const { return static_cast<int>(links_.size()); }

  /// \brief A state with the given DOF values (clamped to the DOF limits), joints rigidly coupled,
  /// nothing stopped. \throws std::invalid_argument on a wrong size or non-finite value.
  HandState initial_state(const Eigen::VectorXd& dof_values) const;

  /// \brief The joint values the state reaches when its DOFs move to `dof_values` in the closing
  /// direction: a joint not stopped follows ratio * q_dof (clamped to its joint limits); a stopped
  /// joint keeps its value. Pure: the state is not changed.
  /// A rigid DOF with any stopped joint does not move at all, and a DOF moving in the opening
  /// direction with any stopped joint stays too (§3.5); a joint in breakaway stays until the DOF
  /// comes back more than 1e-5 (rad or mm, the DOF's unit) below it, then follows again.
  void joints_for(const HandState& state, const Eigen::VectorXd& dof_values, Eigen::VectorXd& joints) const;

  /// \brief Moves the state's DOFs to `dof_values` (clamped to limits) with joints_for, and records
  /// breakaway: a joint whose value falls behind ratio * q_dof by more than 1e-5 (the DOF's unit) is in
  /// breakaway.
  /// The DOF value moves only if one of its joints moved (a finished finger keeps the value at which
  /// it finished).
  void advance(HandState& state, const Eigen::VectorXd& dof_values) const;

  /// \brief A link touched something: every joint from that link's joint back to its chain base is
  /// stopped (GraspIt!'s stopJointsFromLink). The palm stops nothing.
  void stop_from_link(HandState& state, int link) const;

  /// \brief True when DOF `dof` can still close: some joint it drives is neither stopped nor at its
  /// limit, and the DOF is below its max. (A joint in breakaway cannot move while its DOF is above
  /// it, so it does not count; a rigid DOF with any stopped joint cannot close.)
  bool dof_can_close(const HandState& state, int dof) const;

  /// \brief Clears every stop flag (the contacts that caused them are gone); breakaway flags stay,
  /// so a left-behind joint re-engages only once its DOF comes back below it.
  void clear_stops(HandState& state) const;

  /// \brief World pose of every link (palm first) for a palm pose and joint values (rad or mm per joint).
  void link_poses(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                  std::vector<Eigen::Isometry3d>& poses) const;
  /// \brief The same for a `poses` that already holds link_poses(previous_palm, previous_joints):
  /// only the chains whose joint values changed (all of them when the palm moved) are recomputed,
  /// so the result is bit for bit what link_poses gives.
  void update_link_poses(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                         const Eigen::Isometry3d& previous_palm, const Eigen::VectorXd& previous_joints,
                         std::vector<Eigen::Isometry3d>& poses) const;

  /// \name Deprecated: the names before "body" became "link"; kept for one release.
  ///@{
  [[deprecated("use links()")]] const std::vector<LinkModel>& bodies() const { return links(); }
  [[deprecated("use num_links()")]] int num_bodies() const { return num_links(); }
  [[deprecated("use link_index()")]] int body_index(const std::string& name) const { return link_index(name); }
  [[deprecated("use stop_from_link()")]] void stop_from_body(HandState& state, int link) const {
    stop_from_link(state, link);
  }
  [[deprecated("use link_poses()")]] void body_poses(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                                                     std::vector<Eigen::Isometry3d>& poses) const {
    link_poses(palm_pose, joints, poses);
  }
  ///@}

 private:
  friend class detail::HandBuilder;
  void chain_poses(const ChainModel& chain, const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints,
                   std::vector<Eigen::Isometry3d>& poses) const;
  std::string name_;
  std::vector<DofModel> dofs_;
  std::vector<JointModel> joints_;
  std::vector<LinkModel> links_;
  std::vector<ChainModel> chains_;
  Eigen::Vector3d approach_ = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d approach_point_ = Eigen::Vector3d::Zero();
  std::string source_;
  std::vector<std::vector<int>> dof_joints_;  // per DOF, the joints it drives
  std::vector<std::pair<int, int>> self_pairs_;
  std::vector<char> collide_matrix_;                 // num_links^2
  std::vector<std::pair<double, double>> alpha_cs_;  // per joint: cos and sin of its fixed alpha
};

/// \brief The motion of a general (Revolute or Prismatic) joint at joint value q: origin * Rot(axis,
/// q + offset), or origin * Trans((q + offset) axis); the link frame in the frame before the joint.
/// \throws std::invalid_argument for a DH joint (dh_transform is its motion).
Eigen::Isometry3d general_joint_transform(const JointModel& joint, double q);

/// \brief Standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha).
Eigen::Isometry3d dh_transform(double theta, double d, double a, double alpha);

}  // namespace sqgrasp
