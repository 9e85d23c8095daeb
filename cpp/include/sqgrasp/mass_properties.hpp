/// \file mass_properties.hpp
/// \brief Volume, centre of mass and inertia of the solid a closed triangle mesh encloses, by exact
/// polyhedral integrals (each face coned to a reference point gives a signed tetrahedron whose
/// moments are closed-form), so a mesh's rigid body is exactly the mesh's, not a box or sphere guess.
#pragma once

#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>

namespace sqgrasp {

/// Mass properties per unit density: multiply `inertia` by a density to get an inertia tensor.
struct MassProperties {
  double volume = 0.0;                               ///< mm^3
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< centre of the enclosed volume, mm
  /// Inertia tensor about `center` for unit density, mm^5 (times a density in kg/mm^3: kg mm^2).
  Eigen::Matrix3d inertia = Eigen::Matrix3d::Zero();
};

/// \brief Exact mass properties of a closed, outward-oriented mesh (uniform density). Open meshes give
/// meaningless numbers (as volume_centroid does); this only refuses what cannot be a solid.
/// \throws std::invalid_argument when the enclosed volume is not positive (open, inward or flat mesh).
MassProperties mass_properties(const TriangleMesh& mesh);

/// \brief Largest distance (mm) of a vertex outside the plane of any face: 0 for a convex mesh; how far
/// the mesh is from its own convex hull otherwise (a measure, not a yes/no, so callers pick a tolerance).
double convexity_defect(const TriangleMesh& mesh);

}  // namespace sqgrasp
