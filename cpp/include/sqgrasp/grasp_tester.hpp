/// \file grasp_tester.hpp
/// \brief GraspIt!'s kinematic grasp tester (paper §III.A): place the palm, approach along its
/// approach direction until contact, close the fingers with breakaway until each is stopped, collect
/// the contacts and score them.
///
/// Request/result structs in, cached tester bound to one hand and one object (FCL/coal style); the
/// tester is immutable after construction, so any number of threads may call test() at once.
#pragma once

#include "sqgrasp/contact.hpp"
#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/hand.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace sqgrasp {

namespace detail {
struct TesterModel;
}

enum class GraspStatus : int {
  Ok = 0,                ///< approached, closed, contacts collected
  NoContact = 1,         ///< the approach passed the object without touching it
  StartInCollision = 2,  ///< no back-off up to the limit cleared the open hand
  InvalidInput = 3,      ///< non-finite or out-of-range request (batch calls record it instead of throwing)
  StepLimit = 4,         ///< a sweep hit its iteration cap (never seen on valid input; reported, not hidden)
  NoFingerContact = 5,   ///< closed on nothing graspable: no finger link touches, only the palm (object too
                         ///< small for the hand, or outside the fingers' reach); contacts and quality are kept
};
const char* status_name(GraspStatus s);

/// Where a tester's gaps come from (GraspTester::distance_backend()).
enum class DistanceBackendKind : int {
  ExactParts = 0,    ///< GJK on each convex part of a link against a box tree of the object's triangles
  FclReference = 1,  ///< FCL's mesh-mesh distance: TesterOptions::reference_distances, or a hand whose
                     ///< link meshes are not their convex parts laid end to end
};
/// "exact_parts" or "fcl_reference".
const char* distance_backend_name(DistanceBackendKind k);

struct TesterOptions {
  double contact_threshold = 0.2;  ///< mm: links closer than this are in contact (GraspIt!'s THRESHOLD)
  double start_distance = 50.0;    ///< mm the palm starts out along the surface normal (the oracle's 50)
  double backoff_step = 10.0;      ///< mm per back-off step when the start pose collides
  double max_backoff = 500.0;      ///< mm; beyond it the status is StartInCollision
  double merge_distance = 3.0;     ///< mm: GraspIt!'s duplicate-contact radius
  int cone_edges = 8;              ///< friction pyramid edges for the quality
  bool compute_quality = true;     ///< epsilon (and volume, below) from the final contacts
  bool compute_volume = true;      ///< the hull volume (costly: a full 6-D hull)
  int max_iterations = 20000;      ///< cap per sweep (approach, close)
  /// Run the original path: gaps from FCL's mesh-mesh distance and contact candidates from the link's
  /// box (about 25x slower), instead of the exact convex-part queries (GJK on each convex part of a
  /// link against a box tree of the object's triangles) and the per-part contact search. Both give the
  /// same results to rounding; kept as the reference and for benchmarks.
  bool reference_distances = false;
};

/// \brief The range rules of the options, the one place they are written (Python converts types and
/// leaves the ranges to this): contact_threshold in (0, 100], start_distance, max_backoff in [0, 1e5],
/// backoff_step in (0, 1e5], merge_distance in [0, 1e3] (mm), cone_edges in [3, 64], max_iterations in
/// [1, 1e9]. \throws std::invalid_argument naming the first option out of range, its value and the range.
void validate(const TesterOptions& options);

/// A grasp on the surface: point p with outward normal n, roll about the approach, and spread (rad).
struct GraspRequest {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();
  double roll = 0.0;
  double spread = 0.0;
};

struct StageTimes {
  double place = 0, approach = 0, close = 0, contacts = 0, quality = 0;  ///< seconds
};

struct GraspResult {
  GraspStatus status = GraspStatus::InvalidInput;
  double quality = 0.0;                                         ///< L1 epsilon (0 without force closure)
  double volume = 0.0;                                          ///< L1 grasp wrench space volume
  Contacts contacts;                                            ///< object-side contacts, normals into the object
  std::uint64_t link_mask = 0;                                  ///< bit b set when hand link b touches the object
  Eigen::VectorXd dofs;                                         ///< final DOF values, rad or mm (DofModel::unit)
  Eigen::VectorXd joints;                                       ///< final joint values, rad or mm (prismatic)
  std::vector<char> breakaway;                                  ///< per joint
  Eigen::Isometry3d palm_pose = Eigen::Isometry3d::Identity();  ///< after the approach (object frame)
  double approach_distance = 0.0;                               ///< mm travelled from the start pose
  double backoff = 0.0;                                         ///< mm backed off from the requested start
  double min_gap = 0.0;                                         ///< smallest hand-object gap at the end, mm
  int close_iterations = 0;
  int distance_queries = 0;
  StageTimes times;
};

/// Palm pose for a surface grasp (design.md): palm +z = -n, at roll 0 palm +y is object +Z projected
/// onto the plane normal to the approach (object +X at the poles), roll turns right-handed about the
/// approach; the palm face centre sits at p + standoff * n.
Eigen::Isometry3d palm_pose_on_surface(const Eigen::Vector3d& point, const Eigen::Vector3d& normal, double roll,
                                       double standoff);

/// \brief The hand's approach frame in its palm frame: origin at approach_point(), +z along
/// approach_direction() (the shortest-arc rotation from the palm's +z). Identity for the Barrett (approach
/// +z from the palm face centre), and for any hand whose palm frame is already its approach frame.
Eigen::Isometry3d approach_frame(const HandModel& hand);

/// \brief The same for any hand: the hand's approach frame (approach_frame) is put where the Barrett's palm
/// frame goes, so its approach direction is -n and its approach point sits at p + standoff * n. A URDF
/// hand's palm frame is its base link's, wherever the file put it; this is what makes the surface grasp
/// mean the same for it. Bit for bit the four-argument pose when approach_frame(hand) is the identity.
Eigen::Isometry3d palm_pose_on_surface(const HandModel& hand, const Eigen::Vector3d& point,
                                       const Eigen::Vector3d& normal, double roll, double standoff);

class GraspTester {
 public:
  GraspTester(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
              TesterOptions options = {});
  ~GraspTester();

  const HandModel& hand() const { return *hand_; }
  const GraspObject& object() const { return *object_; }
  /// The object, shared: testers with different options built on it share its collision structures.
  const std::shared_ptr<const GraspObject>& object_ptr() const { return object_; }
  const TesterOptions& options() const { return options_; }
  /// Friction coefficient of each hand link against the object's material.
  const std::vector<double>& link_friction() const { return mu_; }
  [[deprecated("use link_friction()")]] const std::vector<double>& body_friction() const { return mu_; }
  /// The distance back-end this tester measures gaps with.
  DistanceBackendKind distance_backend() const;

  /// \throws std::invalid_argument on a non-finite request or a zero normal.
  GraspResult test(const GraspRequest& request) const;
  /// Start from a palm pose (its approach axis as given) with the fingers open at `spread`.
  GraspResult test_pose(const Eigen::Isometry3d& palm_pose, double spread) const;
  /// Many grasps on `threads` threads (0: hardware concurrency). Invalid requests are recorded as
  /// InvalidInput instead of throwing. Results are identical for any thread count.
  std::vector<GraspResult> test_many(const std::vector<GraspRequest>& requests, int threads = 0) const;

 private:
  GraspResult run(const Eigen::Isometry3d& start, double spread) const;
  std::shared_ptr<const HandModel> hand_;
  std::shared_ptr<const GraspObject> object_;
  TesterOptions options_;
  std::vector<double> mu_;
  std::unique_ptr<const detail::TesterModel> model_;
};

}  // namespace sqgrasp
