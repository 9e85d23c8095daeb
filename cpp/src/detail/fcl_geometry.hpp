// FCL's pieces as the core uses them: OBBRSS BVH meshes, exact distance with nearest points, and
// boolean overlap. FCL 0.7's continuous collision is broken (dependencies.md), so sweeps are ours.
#pragma once

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <memory>

#include "detail/aabb_tree.hpp"
#include "detail/winding_tree.hpp"
#include "detail/mesh_distance.hpp"
#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/mesh.hpp"

namespace sqgrasp::detail {

using Bvh = fcl::BVHModel<fcl::OBBRSSd>;

std::shared_ptr<Bvh> make_bvh(const TriangleMesh& mesh);

struct DistanceResult {
  double distance = 0.0;  ///< > 0 when apart; <= 0 means overlapping (FCL is inconsistent there)
  Eigen::Vector3d point_a = Eigen::Vector3d::Zero(), point_b = Eigen::Vector3d::Zero();  ///< world frame
};

DistanceResult distance(const Bvh& a, const Eigen::Isometry3d& pose_a, const Bvh& b, const Eigen::Isometry3d& pose_b);
bool overlap(const Bvh& a, const Eigen::Isometry3d& pose_a, const Bvh& b, const Eigen::Isometry3d& pose_b);

}  // namespace sqgrasp::detail

namespace sqgrasp {
struct GraspObject::Collision {
  std::shared_ptr<detail::Bvh> bvh;   ///< FCL (start-state overlap; the reference distance path)
  detail::AabbTree tree;              ///< triangles near a box (contact generation)
  detail::TriangleBvh distance_tree;  ///< exact convex-part distance queries
  detail::WindingTree winding;        ///< inside test (start-state overlap)
};
}  // namespace sqgrasp
