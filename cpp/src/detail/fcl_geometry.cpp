#include "detail/fcl_geometry.hpp"

#include <vector>

namespace sqgrasp::detail {

std::shared_ptr<Bvh> make_bvh(const TriangleMesh& mesh) {
  std::vector<fcl::Vector3d> points(mesh.vertices.rows());
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) points[i] = mesh.vertices.row(i).transpose();
  std::vector<fcl::Triangle> triangles(mesh.faces.rows());
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f)
    triangles[f] = fcl::Triangle(mesh.faces(f, 0), mesh.faces(f, 1), mesh.faces(f, 2));
  auto bvh = std::make_shared<Bvh>();
  bvh->beginModel(static_cast<int>(triangles.size()), static_cast<int>(points.size()));
  bvh->addSubModel(points, triangles);
  bvh->endModel();
  bvh->computeLocalAABB();
  return bvh;
}

DistanceResult distance(const Bvh& a, const Eigen::Isometry3d& pose_a, const Bvh& b, const Eigen::Isometry3d& pose_b) {
  fcl::DistanceRequestd request(true);
  fcl::DistanceResultd result;
  fcl::distance(&a, pose_a, &b, pose_b, request, result);
  DistanceResult out;
  out.distance = result.min_distance;
  out.point_a = result.nearest_points[0];
  out.point_b = result.nearest_points[1];
  return out;
}

bool overlap(const Bvh& a, const Eigen::Isometry3d& pose_a, const Bvh& b, const Eigen::Isometry3d& pose_b) {
  fcl::CollisionRequestd request;
  fcl::CollisionResultd result;
  fcl::collide(&a, pose_a, &b, pose_b, request, result);
  return result.isCollision();
}

}  // namespace sqgrasp::detail
