// The grasp tester's model/data split (Pinocchio's Model and Data): `TesterModel` is what a tester
// precomputes once for one hand and one object and never changes (safe to share between threads);
// `Workspace` is everything one grasp test mutates. The stages (detail/tester_stages.hpp) are free
// functions over the two.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "detail/distance_backend.hpp"
#include "detail/fcl_geometry.hpp"
#include "detail/mesh_distance.hpp"
#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/hand.hpp"

namespace sqgrasp::detail {

/// What the tester precomputes about each hand link.
struct LinkGeometry {
  std::shared_ptr<Bvh> bvh;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> vertices;  ///< link frame
  Faces faces;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normals;  ///< link frame, unit (0 if degenerate)
  std::vector<ConvexPart> parts;  ///< the link's convex parts (exact distance queries)
  std::vector<int> face_part;     ///< part of each face of the merged mesh
  double radius = 0;              ///< max vertex distance from the link frame origin
  /// Upper bounds of a vertex's distance from each joint axis up the chain: (joint, radius) pairs.
  std::vector<std::pair<int, double>> lever;
  /// The merged mesh is the parts laid end to end (what hand files give): the per-part queries apply.
  bool parts_match_mesh = true;
};

/// Everything a tester knows before the first grasp; immutable after construction.
struct TesterModel {
  /// \throws std::invalid_argument on a link without convex parts. The options are taken as they
  /// are (GraspTester validates them first).
  TesterModel(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
              const TesterOptions& options);
  TesterModel(const TesterModel&) = delete;
  TesterModel& operator=(const TesterModel&) = delete;

  std::shared_ptr<const HandModel> hand_ptr;
  std::shared_ptr<const GraspObject> object_ptr;
  const HandModel& hand;
  const GraspObject& object;
  TesterOptions options;
  std::vector<LinkGeometry> links;
  std::vector<std::pair<int, int>> self_pairs;
  int spread_dof = -1;
  std::vector<double> mu;  ///< friction of each link against the object's material
  /// The object's bounding sphere about its centre: the largest centre-to-vertex distance. The same as
  /// GraspObject::max_radius() unless the object was given its own torque scale, which bounds nothing.
  double object_radius = 0;
  /// Exact convex parts unless the options ask for FCL or some link's mesh is not its parts laid end
  /// to end (anything else is measured with FCL on the mesh).
  std::unique_ptr<const DistanceBackend> distance;
};

/// The per-call workspace: everything one grasp test mutates.
struct Workspace {
  /// Hand open at `spread` (the spread DOF, if any), palm at `start`, link poses computed.
  Workspace(const TesterModel& m, const Eigen::Isometry3d& start, double spread);

  HandState state;
  Eigen::Isometry3d start;               ///< the requested palm pose
  Eigen::Isometry3d palm;                ///< the current palm pose
  Eigen::Vector3d approach;              ///< unit approach direction in the object frame
  std::vector<Eigen::Isometry3d> poses;  ///< per link, at `palm` and `state.joints`
  int queries = 0;                       ///< distance queries so far
  int version = 0;                       ///< counts update_poses()
  ExactPartsScratch parts;               ///< the exact back-end's per-call state (unused by FCL)

  /// Recomputes `poses` after `palm` or `state` changed (only the chains that moved).
  void update_poses(const HandModel& hand);

 private:
  // The palm and joints `poses` were computed for.
  Eigen::Isometry3d posed_palm_{};
  Eigen::VectorXd posed_joints_{};
};

}  // namespace sqgrasp::detail
