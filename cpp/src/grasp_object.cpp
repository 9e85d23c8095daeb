#include "sqgrasp/grasp_object.hpp"

#include <cmath>
#include <future>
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

GraspObject::GraspObject(PreparedSurface surface, Material material, const Eigen::Vector3d& center, double torque_scale)
    : mesh_(std::move(surface.mesh)),
      input_report_(surface.input_report),
      repairs_(surface.repairs),
      solid_(surface.solid),
      material_(material),
      center_(center),
      max_radius_(torque_scale) {
  if (!center.allFinite()) throw std::invalid_argument("center must be finite (mm)");
  if (!(torque_scale > 0.0) || !std::isfinite(torque_scale)) {
    throw std::invalid_argument("torque_scale = " + std::to_string(torque_scale) +
                                " is out of range: allowed 0 < torque_scale < inf (mm)");
  }
  // What cannot be trusted without a look costs one pass: finite vertices, indices in range.
  if (!mesh_.vertices.allFinite())
    throw std::invalid_argument("object mesh is not usable: vertices are not all finite");
  if (mesh_.faces.rows() == 0) throw std::invalid_argument("object mesh is not usable: mesh has no faces");
  if (mesh_.faces.minCoeff() < 0 || mesh_.faces.maxCoeff() >= mesh_.vertices.rows())
    throw std::invalid_argument("object mesh is not usable: face indices are out of range");
  build_structures();
}

void GraspObject::build() {
  input_report_ = check_mesh(mesh_);
  if (!input_report_.ok()) {
    try {
      mesh_ = prepare_surface(mesh_, -1.0, &repairs_);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(std::string("object mesh is not usable: ") + e.what());
    }
    solid_ = check_mesh(mesh_).ok();
  }
  build_structures();
}

void GraspObject::build_structures() {
  face_normals_.resize(mesh_.faces.rows(), 3);
  for (Eigen::Index f = 0; f < mesh_.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh_.vertices.row(mesh_.faces(f, 0));
    const Eigen::Vector3d b = mesh_.vertices.row(mesh_.faces(f, 1));
    const Eigen::Vector3d c = mesh_.vertices.row(mesh_.faces(f, 2));
    face_normals_.row(f) = (b - a).cross(c - a).normalized();
  }
  collision_ = std::make_unique<Collision>();
  // FCL's OBB-RSS tree costs as much as the other three together (1.4 s of 2.1 s for 230k faces), so it
  // is built on a second thread; each structure is built exactly as it would be alone.
  auto fcl_tree = std::async(std::launch::async, [this] { return detail::make_bvh(mesh_); });
  collision_->tree = detail::AabbTree(mesh_);
  collision_->distance_tree = detail::TriangleBvh(mesh_);
  collision_->winding = detail::WindingTree(mesh_);
  collision_->bvh = fcl_tree.get();
}

GraspObject::~GraspObject() = default;

bool GraspObject::contains(const Eigen::Vector3d& p) const {
  return std::abs(collision_->winding.winding_number(p)) > 0.5;
}

}  // namespace sqgrasp
