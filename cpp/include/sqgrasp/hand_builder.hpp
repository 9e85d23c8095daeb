/// \file hand_builder.hpp
/// \brief A hand as plain data (HandDescription), whatever it was read from, and the one builder that
/// turns it into a HandModel: HandModel::build checks the description and makes every invariant the
/// model keeps (DOF -> joint table, the tightest DOF limits, the collision matrix and self-collision
/// pairs, each joint's cached trigonometry, each link's merged mesh).
///
/// Readers only read: HandModel::from_json_text is hand_description_from_json_text (hand_file.cpp)
/// followed by HandModel::build. A URDF or MJCF reader is a second reader filling the same struct, never
/// a second copy of the building. The description is in the model's units (mm, rad) and frames: a
/// reader converts degrees, cm or m, and named shapes at its own edge.
///
/// Field names follow the hand file's, so that the builder's errors name the field the way the JSON
/// reader's do ("chains[1].joints[0].dof: DOF \"grap\" is not in dofs"); a reader of another format
/// maps them back to its own elements if it wants (HandModel::from_json_text adds " (in <source>)").
///
/// Joints come in two forms (JointType): the DH revolute joints of the Barrett, and general URDF-style
/// joints, revolute or prismatic, with a fixed `origin` (the joint frame in the previous link's frame,
/// URDF's <origin xyz rpy>) and a unit `axis`: the link pose is origin * Rot(axis, ratio q + offset)
/// for a revolute joint and origin * Trans(axis (ratio q + offset)) for a prismatic one, so the link
/// frames are the URDF link frames and the parts are given in them. URDF's <mimic multiplier offset>
/// is this struct's ratio and offset; an actuated joint is a DOF with ratio 1. A chain may mix forms.
/// A prismatic joint's value and limits are mm, so HandState::joints mixes mm and rad per joint and a
/// DOF has a unit (DofUnit); the ratio maps the DOF's unit onto the joint's. Fixed joints are not a
/// type: a reader folds them into the next joint's origin or into a chain's base.
///
/// What the next readers will need (not implemented):
/// - Several independent DOFs per chain, branching trees (a dexterous hand's palm with a thumb
///   carrying two chains) and fixed joints: a fixed joint folds into the next joint's origin or into a
///   chain's base; a tree is a chain per branch whose base is a link of another chain (a `parent`
///   link here), which stop_from_link must then follow upward.
/// - The palm frame is the palm link's frame (a URDF's chosen base link); the approach, closing DOFs,
///   speeds and materials come from the side file design.md names, in these same fields.
#pragma once

#include "sqgrasp/hand.hpp"
#include "sqgrasp/materials.hpp"
#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <utility>
#include <vector>

namespace sqgrasp {

/// \brief A rigid link of the hand (the palm or a finger link): its name, material and collision geometry.
struct LinkDescription {
  std::string name;  ///< non-empty, unique among the hand's links
  Material material = Material::Plastic;
  /// At least one part, each a closed, outward mesh that is its own convex hull (the builder checks:
  /// the tester's exact distances treat a part as the hull of its vertices, so a non-convex part would
  /// be measured wrong without a word). In the link frame, mm; for a finger link, the frame after its joint
  /// (for the Barrett: origin at the distal joint, the link along -x).
  std::vector<TriangleMesh> parts;
};
/// The name before sqgrasp settled on "link" for a hand's rigid parts; kept one release.
using BodyDescription [[deprecated("use LinkDescription")]] = LinkDescription;

/// \brief A joint and the link after it; q = ratio * (DOF value) limited to [min, max]. By `type`:
/// - DH: Rz(theta) Tz(d) Tx(a) Rx(alpha) with theta = q + theta_offset (origin, axis, offset unused);
/// - Revolute / Prismatic: origin * Rot(axis, m) or origin * Trans(m axis), m = q + offset (the DH
///   fields unused). The builder normalises the axis.
struct JointDescription {
  /// Unique among the hand's joints; empty: the builder names it "<chain name>_joint<k>", k = 1, 2, ...
  /// its place in its chain.
  std::string name;
  JointType type = JointType::DH;
  std::string dof;     ///< name of the DOF in HandDescription::dofs that drives it
  double ratio = 1.0;  ///< coupling: q = ratio * DOF value; finite, non-zero (negative closes the other way)
  double theta_offset = 0.0, d = 0.0, a = 0.0, alpha = 0.0;  ///< DH: rad, mm, mm, rad
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();  ///< general: rigid, mm
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();           ///< general: finite, non-zero
  double offset = 0.0;                                       ///< general: rad (revolute) or mm (prismatic)
  double min = 0.0, max = 0.0;                               ///< limits of q, rad (mm if prismatic); min <= max
  LinkDescription link;                                      ///< the link this joint moves
};

/// \brief A serial chain (finger): its base in the palm frame and its joints from the base outward.
struct ChainDescription {
  std::string name;                                        ///< unique among the chains
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();  ///< palm frame -> frame of the first joint
  std::vector<JointDescription> joints;                    ///< at least one
};

/// \brief A motor (DOF). Its joints name it; its limits are tightened by theirs (joint limits / ratio).
struct DofDescription {
  std::string name;  ///< non-empty, unique among the DOFs
  /// Rigid: all its joints move or none; Breakaway: a stopped joint stays while the others go on
  /// (graspit-facts.md §3.5).
  DofType type = DofType::Rigid;
  DofUnit unit = DofUnit::Rad;  ///< of its value, limits and close_velocity
  double min = 0.0, max = 0.0;  ///< rad or mm (unit); min <= max
  /// Closing speed relative to the other DOFs (0: held while closing), unit per unit of the close parameter.
  double close_velocity = 0.0;
};

/// \brief Which link pairs can collide with each other.
enum class SelfCollisionRule {
  GraspIt,  ///< graspit-facts.md §1.8: palm vs the first link of each chain off, links of one chain off, all else on
  All,      ///< every pair on
  None,     ///< every pair off
};

struct SelfCollisionDescription {
  SelfCollisionRule rule = SelfCollisionRule::GraspIt;
  /// Exceptions to the rule, by link name; a pair may be listed once in both lists together.
  std::vector<std::pair<std::string, std::string>> enable, disable;
};

/// \brief A whole hand as plain data, in mm and rad: everything HandModel::build needs.
struct HandDescription {
  std::string name;
  std::string source;  ///< where it was read from (HandModel::source())
  /// Where the approach starts and its direction, in the palm frame (mm; the direction need not be
  /// unit, the builder normalises it; it must not be zero).
  Eigen::Vector3d approach_point = Eigen::Vector3d::Zero();
  Eigen::Vector3d approach_direction = Eigen::Vector3d::UnitZ();
  std::vector<DofDescription> dofs;      ///< at least one; each driven by at least one joint
  LinkDescription palm;                  ///< link 0; its frame is the palm frame
  std::vector<ChainDescription> chains;  ///< at least one; links are numbered palm, then chain by chain
  SelfCollisionDescription self_collision;
};

/// \brief Reads a hand file's text (JSON, the format of barrett.json; "version" 1, or 2 for the general
/// joints, mm DOFs, matrix steps and mesh parts) into a description, resolving named shapes into parts
/// and degrees into radians. Only the file's own rules are checked here (types,
/// known fields, units, ranges written lo < hi); everything about the hand itself is HandModel::build's.
/// \throws std::invalid_argument naming the field, with " (in <source>)" at the end.
HandDescription hand_description_from_json_text(const std::string& text, const std::string& source = "<string>");

/// \brief Throws std::invalid_argument naming `what` unless `part` is a closed, outward mesh equal to
/// its own convex hull: every face's plane supports all its vertices and every vertex lies on a face,
/// to within 1e-9 of the part's size (its bounding-box diagonal). Used by HandModel::build for every
/// part; exposed for readers that want to check geometry before building.
void check_convex_part(const TriangleMesh& part, const std::string& what);

}  // namespace sqgrasp
