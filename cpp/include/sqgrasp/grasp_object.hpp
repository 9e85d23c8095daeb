/// \file grasp_object.hpp
/// \brief The object to grasp: a triangle mesh (closed or not) with its material, centre of mass, torque
/// scale and collision structures, built once and shared read-only by every grasp test.
///
/// Whatever the object is (a superquadric, a mesh file, later fitted or composite superquadrics), the
/// tester sees only this: its mesh (world frame, mm), the centre torques are taken about and the torque
/// scale R. Both default to GraspIt!'s (surface centroid; largest centre-to-vertex distance) or are given.
///
/// Any triangle mesh is an object, as in GraspIt!: a closed, outward mesh is used exactly as given; any
/// other (open, a soup, duplicate vertices, degenerate faces, several pieces) goes through
/// prepare_surface first, and what was found and changed stays readable (input_report(), repairs()).
#pragma once

#include "sqgrasp/materials.hpp"
#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>

#include <memory>

namespace sqgrasp {

/// \brief A surface prepare_surface already made, with what the mesh was before: building an object from
/// it skips checking and preparing again (a fifth of building a 100k-face object). Only for
/// prepare_surface's output, unchanged or moved rigidly: anything else would get wrong normals.
struct PreparedSurface {
  TriangleMesh mesh;        ///< prepare_surface's output (or the mesh itself when it was ok())
  MeshReport input_report;  ///< check_mesh of the mesh before preparing
  SurfaceRepairs repairs;   ///< what preparing changed
  bool solid = false;       ///< check_mesh(mesh).ok()
};

class GraspObject {
 public:
  /// \throws std::invalid_argument when the mesh cannot be a surface (non-finite vertices, indices out
  /// of range, no faces or only degenerate ones; the message says which).
  explicit GraspObject(TriangleMesh mesh, Material material = Material::Metal);
  /// A user-given centre of mass (mm); R is the largest distance from it to a vertex.
  /// \throws std::invalid_argument as above, or when `center` is not finite.
  GraspObject(TriangleMesh mesh, Material material, const Eigen::Vector3d& center);
  /// A user-given centre of mass (mm) and torque scale R (mm, finite, > 0).
  /// \throws std::invalid_argument as above, or naming torque_scale when it is out of range.
  GraspObject(TriangleMesh mesh, Material material, const Eigen::Vector3d& center, double torque_scale);
  /// From an already prepared surface (see PreparedSurface), with its centre and torque scale.
  /// \throws std::invalid_argument on non-finite vertices, indices out of range, no faces, or a centre or
  /// torque scale out of range.
  GraspObject(PreparedSurface surface, Material material, const Eigen::Vector3d& center, double torque_scale);
  ~GraspObject();
  GraspObject(const GraspObject&) = delete;
  GraspObject& operator=(const GraspObject&) = delete;

  const TriangleMesh& mesh() const { return mesh_; }
  Material material() const { return material_; }
  /// The centre torques are taken about: by default GraspIt!'s centre of gravity, the area-weighted
  /// surface centroid; or the one given.
  const Eigen::Vector3d& center() const { return center_; }
  const Eigen::Vector3d& center_of_mass() const { return center_; }  ///< the same as center()
  /// The torque scale R of the quality: by default GraspIt!'s maxRadius, the largest centre-to-vertex
  /// distance; or the one given.
  double max_radius() const { return max_radius_; }
  double torque_scale() const { return max_radius_; }  ///< the same as max_radius()
  /// Unit outward normal of each face.
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>& face_normals() const { return face_normals_; }
  /// Inside test by the generalised winding number thresholded at 1/2 (Jacobson et al. 2013): exact for
  /// a closed mesh, and the natural extension to open ones (a sphere missing a cap still has an inside).
  bool contains(const Eigen::Vector3d& point) const;
  /// What check_mesh found in the mesh as given.
  const MeshReport& input_report() const { return input_report_; }
  /// What prepare_surface changed (all zero when the mesh was closed and outward as given).
  const SurfaceRepairs& repairs() const { return repairs_; }
  /// True when the mesh used is closed and outward (a solid): face normals then point out of it. On any
  /// other mesh a face has no outside, and contact normals are taken from the side the hand is on.
  bool solid() const { return solid_; }

  struct Collision;  ///< FCL model and triangle tree (private to the core)
  const Collision& collision() const { return *collision_; }

 private:
  void build();             // checks (and prepares) the mesh, then build_structures()
  void build_structures();  // face normals and collision structures

  TriangleMesh mesh_;
  MeshReport input_report_;
  SurfaceRepairs repairs_;
  bool solid_ = true;
  Material material_;
  Eigen::Vector3d center_;
  double max_radius_;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> face_normals_;
  std::unique_ptr<Collision> collision_;
};

}  // namespace sqgrasp
