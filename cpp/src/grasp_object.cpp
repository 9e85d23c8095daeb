#include "sqgrasp/grasp_object.hpp"

#include <cmath>
#include <stdexcept>

#include "detail/fcl_geometry.hpp"

namespace sqgrasp {

GraspObject::GraspObject(TriangleMesh mesh, Material material) : mesh_(std::move(mesh)), material_(material) {
  build();
  center_ = surface_centroid(mesh_);
  max_radius_ = sqgrasp::max_radius(mesh_, center_);
}

GraspObject::GraspObject(TriangleMesh mesh, Material material, const Eigen::Vector3d& center)
    : mesh_(std::move(mesh)), material_(material), center_(center) {
  if (!center.allFinite()) throw std::invalid_argument("center must be finite (mm)");
  build();
  max_radius_ = sqgrasp::max_radius(mesh_, center_);
}

GraspObject::GraspObject(TriangleMesh mesh, Material material, const Eigen::Vector3d& center, double torque_scale)
    : mesh_(std::move(mesh)), material_(material), center_(center), max_radius_(torque_scale) {
  if (!center.allFinite()) throw std::invalid_argument("center must be finite (mm)");
  if (!(torque_scale > 0.0) || !std::isfinite(torque_scale)) {
    throw std::invalid_argument("torque_scale = " + std::to_string(torque_scale) +
                                " is out of range: allowed 0 < torque_scale < inf (mm)");
  }
  build();
}

void GraspObject::build() {
  const MeshReport report = check_mesh(mesh_);
  if (!report.ok()) throw std::invalid_argument("object mesh is not usable: " + report.problem());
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
  return std::abs(winding_number(mesh_.vertices, mesh_.faces, p)) > 0.5;
}

}  // namespace sqgrasp
