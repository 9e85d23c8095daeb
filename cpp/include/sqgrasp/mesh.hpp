/// \file mesh.hpp
/// \brief Triangle meshes: the one geometry type the tester, the hand and the objects share.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>

namespace sqgrasp {

using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// \brief An indexed triangle mesh in millimetres.
struct TriangleMesh {
  Vertices vertices;  ///< V x 3, mm
  Faces faces;        ///< F x 3 vertex indices, counter-clockwise seen from outside
};

/// \brief What check_mesh found; `ok()` when the mesh is a closed, outward, non-degenerate solid.
struct MeshReport {
  bool finite = true;                 ///< every vertex finite
  bool indices_valid = true;          ///< every face index in [0, V)
  bool closed = true;                 ///< every edge shared by exactly two faces
  bool consistently_oriented = true;  ///< each shared edge traversed in opposite directions
  int degenerate_faces = 0;           ///< faces with a repeated index or zero area
  double signed_volume = 0.0;         ///< mm^3, positive when outward oriented
  int euler_characteristic = 0;       ///< V - E + F
  bool ok() const {
    return finite && indices_valid && closed && consistently_oriented && degenerate_faces == 0 && signed_volume > 0.0;
  }
  /// The first failing property in words ("" when ok()).
  std::string problem() const;
};

/// \brief Checks the properties the grasp tester relies on (closed, oriented, outward, finite).
MeshReport check_mesh(const TriangleMesh& mesh);

/// \brief Signed volume (divergence theorem); positive for an outward-oriented closed mesh.
double signed_volume(const TriangleMesh& mesh);

/// \brief Area-weighted centroid of the surface (GraspIt!'s default centre of gravity).
Eigen::Vector3d surface_centroid(const TriangleMesh& mesh);

/// \brief Generalised winding number of a closed mesh around `point` (the summed solid angles of its
/// faces over 4 pi, Van Oosterom-Strackee): 1 inside, 0 outside, for any closed mesh.
double winding_number(const Vertices& vertices, const Faces& faces, const Eigen::Vector3d& point);

/// \brief Largest distance from `center` to a vertex (GraspIt!'s torque scale "maxRadius").
double max_radius(const TriangleMesh& mesh, const Eigen::Vector3d& center);

}  // namespace sqgrasp
