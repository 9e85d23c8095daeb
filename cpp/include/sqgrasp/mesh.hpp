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
  int boundary_edges = 0;             ///< edges of exactly one face (an open mesh's rims)
  int nonmanifold_edges = 0;          ///< edges of three or more faces
  int components = 0;                 ///< vertex-connected pieces of the faces
  /// Could be a surface at all: finite, valid indices and at least one non-degenerate face. Anything
  /// usable is a grasp object (prepare_surface makes a surface of it); the rest is refused.
  bool usable() const { return finite && indices_valid && faces > degenerate_faces; }
  int faces = 0;     ///< face count
  int vertices = 0;  ///< vertex count
  bool ok() const {
    return finite && indices_valid && closed && consistently_oriented && degenerate_faces == 0 && signed_volume > 0.0;
  }
  /// The first failing property in words ("" when ok()).
  std::string problem() const;
};

/// \brief Checks the properties the grasp tester relies on (closed, oriented, outward, finite).
MeshReport check_mesh(const TriangleMesh& mesh);

/// \brief What prepare_surface changed.
struct SurfaceRepairs {
  int merged_vertices = 0;        ///< vertices merged into an earlier one within the tolerance
  int dropped_faces = 0;          ///< degenerate faces (repeated index after the merge, or zero area)
  int unreferenced_vertices = 0;  ///< vertices no face uses, dropped
  int flipped_faces = 0;          ///< faces turned to agree with their neighbours or face outward
  double merge_tolerance = 0.0;   ///< mm, the tolerance used
};

/// \brief The surface a grasp tester can take, from any triangle mesh (a scan, a CAD export, a soup):
/// vertices within `merge_tolerance` of an earlier vertex are merged (a negative tolerance means 1e-6
/// of the bounding-box diagonal), degenerate faces and unreferenced vertices dropped, and the faces of
/// each connected piece turned to agree across their shared edges and to face outward (positive
/// volume about the piece's centroid; exact for a closed piece). A mesh that is already ok() comes back
/// unchanged. Fills `repairs` when given.
/// \throws std::invalid_argument when the mesh cannot be a surface: non-finite vertices, indices out of
/// range, no faces, or only degenerate faces (the message says which).
TriangleMesh prepare_surface(const TriangleMesh& mesh, double merge_tolerance = -1.0,
                             SurfaceRepairs* repairs = nullptr);

/// \brief Centroid of the solid a closed, outward mesh encloses (uniform density), mm.
/// Meaningless for an open mesh (use surface_centroid).
Eigen::Vector3d volume_centroid(const TriangleMesh& mesh);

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
