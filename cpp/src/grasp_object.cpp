#include "sqgrasp/grasp_object.hpp"

#include <cmath>
#include <stdexcept>

#include "detail/fcl_geometry.hpp"

namespace sqgrasp {

GraspObject::GraspObject(TriangleMesh mesh, Material material) : mesh_(std::move(mesh)), material_(material) {
  const MeshReport report = check_mesh(mesh_);
  if (!report.ok()) throw std::invalid_argument("object mesh is not usable: " + report.problem());
  center_ = surface_centroid(mesh_);
  max_radius_ = sqgrasp::max_radius(mesh_, center_);
  face_normals_.resize(mesh_.faces.rows(), 3);
  for (Eigen::Index f = 0; f < mesh_.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh_.vertices.row(mesh_.faces(f, 0));
    const Eigen::Vector3d b = mesh_.vertices.row(mesh_.faces(f, 1));
    const Eigen::Vector3d c = mesh_.vertices.row(mesh_.faces(f, 2));
    face_normals_.row(f) = (b - a).cross(c - a).normalized();
  }
  collision_ = std::make_unique<Collision>();
  collision_->bvh = detail::make_bvh(mesh_);
  collision_->tree = detail::AabbTree(mesh_);
  collision_->distance_tree = detail::TriangleBvh(mesh_);
}

GraspObject::~GraspObject() = default;

bool GraspObject::contains(const Eigen::Vector3d& p) const {
  // Generalised winding number: the solid angle of every face seen from p (Van Oosterom-Strackee),
  // summed; 1 inside, 0 outside, for any closed mesh.
  double omega = 0.0;
  for (Eigen::Index f = 0; f < mesh_.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh_.vertices.row(mesh_.faces(f, 0)).transpose() - p;
    const Eigen::Vector3d b = mesh_.vertices.row(mesh_.faces(f, 1)).transpose() - p;
    const Eigen::Vector3d c = mesh_.vertices.row(mesh_.faces(f, 2)).transpose() - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    const double num = a.dot(b.cross(c));
    const double den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    omega += 2.0 * std::atan2(num, den);
  }
  return std::abs(omega) > 2.0 * 3.14159265358979323846;  // |winding| > 1/2
}

}  // namespace sqgrasp
