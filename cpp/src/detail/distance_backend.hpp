// The grasp tester's distance back-end: every hand-object and hand-hand gap the stages ask for, and
// the object faces the contact search looks at. Two implementations give the same results to rounding:
// `ExactPartsBackend` (GJK on each convex part of a link against the object's triangle box tree,
// detail/mesh_distance.hpp) and `FclReferenceBackend` (FCL's mesh-mesh distance, and contact
// candidates from the link's box: the original path, about 25x slower). The back-ends are immutable;
// what a query leaves for the next one (posed parts, warm starts) lives in the caller's Workspace.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <vector>

#include "detail/gjk.hpp"
#include "detail/mesh_distance.hpp"
#include "sqgrasp/grasp_tester.hpp"

namespace sqgrasp::detail {

struct TesterModel;
struct Workspace;

/// The object faces that may hold a contact of one link, for the contact search (detail/contact_search.hpp).
struct ContactCandidates {
  std::vector<int> faces;                ///< object faces, increasing
  std::vector<std::uint64_t> part_mask;  ///< per face: the link's parts it is close to (empty: every part)
  bool skip_apart = false;               ///< skip triangle pairs surely apart (a plane test, lossless)
  void clear() {
    faces.clear();
    part_mask.clear();
    skip_apart = false;
  }
};

class DistanceBackend {
 public:
  virtual ~DistanceBackend() = default;
  virtual DistanceBackendKind kind() const = 0;
  /// Sizes this back-end's per-call state in `ws` (once per grasp, before the first query).
  virtual void prepare(const TesterModel& m, Workspace& ws) const = 0;
  /// Link b against the object at ws.poses[b]: the gap (0 or less when they overlap) and the closest
  /// point of the link and of the object (world frame). Counts one query.
  virtual double object_gap(const TesterModel& m, Workspace& ws, int b, Eigen::Vector3d& on_hand,
                            Eigen::Vector3d& on_object) const = 0;
  /// Self-collision pair k (TesterModel::self_pairs): the gap between its two links. Counts one query.
  virtual double pair_gap(const TesterModel& m, Workspace& ws, int k) const = 0;
  /// The contacts stage's query of link b: the gap (hit.distance; 0 or less on overlap) with the closest
  /// pair (on_part on the link, on_mesh on the object). Counts one query.
  virtual MeshHit contact_hit(const TesterModel& m, Workspace& ws, int b) const = 0;
  /// The object faces that may lie within `threshold` of link b; `hit` is contact_hit's answer.
  virtual void contact_candidates(const TesterModel& m, Workspace& ws, int b, const MeshHit& hit, double threshold,
                                  ContactCandidates& out) const = 0;
};

/// Per-call state of the exact back-end: each link's parts posed at the current configuration
/// (recomputed when a link is queried after the poses changed) and where the last query of each part ended.
struct ExactPartsScratch {
  std::vector<int> posed_version;
  std::vector<Eigen::Isometry3d> posed_pose;  ///< the pose each link's parts were last posed at
  std::vector<int> pose_generation;           ///< per link: counts the reposings of its parts
  /// Per link: the last object query's answer and the pose generation it was asked at. A link asked
  /// again without having moved (a stopped finger in the contacts stage, the first close step after
  /// the approach) gets that answer: the same minimum over the same triangles.
  std::vector<MeshHit> object_hit;
  std::vector<int> object_hit_generation;
  std::vector<std::vector<PosedPart>> posed;
  std::vector<std::vector<PartWarmStart>> warm;
  std::vector<std::vector<int>> part_order;  ///< per link: parts, the last closest first
  /// Per self pair and part pair: where the last GJK between the two parts ended.
  struct PairWarm {
    int ia = 0, ib = 0;
    GjkSimplex simplex;
  };
  std::vector<std::vector<PairWarm>> pair_warm;
};

class ExactPartsBackend final : public DistanceBackend {
 public:
  DistanceBackendKind kind() const override { return DistanceBackendKind::ExactParts; }
  void prepare(const TesterModel& m, Workspace& ws) const override;
  double object_gap(const TesterModel& m, Workspace& ws, int b, Eigen::Vector3d& on_hand,
                    Eigen::Vector3d& on_object) const override;
  double pair_gap(const TesterModel& m, Workspace& ws, int k) const override;
  MeshHit contact_hit(const TesterModel& m, Workspace& ws, int b) const override;
  /// Faces closer than the threshold to some part, each with the parts it is close to (lossless: a
  /// face farther than that from a part is farther from each of its triangles).
  void contact_candidates(const TesterModel& m, Workspace& ws, int b, const MeshHit& hit, double threshold,
                          ContactCandidates& out) const override;

  /// Link b's parts posed at ws.poses[b].
  const std::vector<PosedPart>& posed_parts(const TesterModel& m, Workspace& ws, int b) const;

 private:
  MeshHit nearest(const TesterModel& m, Workspace& ws, int b) const;
};

class FclReferenceBackend final : public DistanceBackend {
 public:
  DistanceBackendKind kind() const override { return DistanceBackendKind::FclReference; }
  void prepare(const TesterModel&, Workspace&) const override {}
  double object_gap(const TesterModel& m, Workspace& ws, int b, Eigen::Vector3d& on_hand,
                    Eigen::Vector3d& on_object) const override;
  double pair_gap(const TesterModel& m, Workspace& ws, int k) const override;
  MeshHit contact_hit(const TesterModel& m, Workspace& ws, int b) const override;
  /// Faces whose boxes meet the link's world box grown by the threshold (every part, no skips).
  void contact_candidates(const TesterModel& m, Workspace& ws, int b, const MeshHit& hit, double threshold,
                          ContactCandidates& out) const override;
};

/// mm added to the contact threshold before a face or a triangle pair is skipped as too far apart
/// (rounding of the 15 feature tests is about 1e-13 mm at object sizes up to a metre).
constexpr double kSkipMargin = 1e-7;

}  // namespace sqgrasp::detail
