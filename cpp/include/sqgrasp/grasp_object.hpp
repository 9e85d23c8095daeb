/// \file grasp_object.hpp
/// \brief The object to grasp: a closed triangle mesh with its material, centre of gravity, torque
/// scale and collision structures, built once and shared read-only by every grasp test.
#pragma once

#include "sqgrasp/materials.hpp"
#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>

#include <memory>

namespace sqgrasp {

class GraspObject {
 public:
  /// \throws std::invalid_argument when the mesh is not closed, outward, finite and non-degenerate
  /// (the message names the failing property).
  explicit GraspObject(TriangleMesh mesh, Material material = Material::Metal);
  ~GraspObject();
  GraspObject(const GraspObject&) = delete;
  GraspObject& operator=(const GraspObject&) = delete;

  const TriangleMesh& mesh() const { return mesh_; }
  Material material() const { return material_; }
  /// GraspIt!'s default centre of gravity: the area-weighted surface centroid.
  const Eigen::Vector3d& center() const { return center_; }
  /// GraspIt!'s maxRadius: the largest centre-to-vertex distance, the torque scale of the quality.
  double max_radius() const { return max_radius_; }
  /// Unit outward normal of each face.
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& face_normals() const { return face_normals_; }
  /// Winding-number inside test (robust for any closed mesh).
  bool contains(const Eigen::Vector3d& point) const;

  struct Collision;  ///< FCL model and triangle tree (private to the core)
  const Collision& collision() const { return *collision_; }

 private:
  TriangleMesh mesh_;
  Material material_;
  Eigen::Vector3d center_;
  double max_radius_;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normals_;
  std::unique_ptr<Collision> collision_;
};

}  // namespace sqgrasp
