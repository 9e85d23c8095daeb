#include "sqgrasp/mass_properties.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sqgrasp {

MassProperties mass_properties(const TriangleMesh& mesh) {
  // Moments about a point near the mesh (its first vertex) rather than the origin: a mesh far from
  // the origin would otherwise lose digits to cancellation in the parallel-axis shift.
  const Eigen::Vector3d ref =
      mesh.vertices.rows() ? Eigen::Vector3d(mesh.vertices.row(0).transpose()) : Eigen::Vector3d::Zero();
  double six_v = 0.0;                                // 6 x volume
  Eigen::Vector3d first = Eigen::Vector3d::Zero();   // 24 x integral of x
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  // 120 x integral of x x^T
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)).transpose() - ref;
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1)).transpose() - ref;
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2)).transpose() - ref;
    const double d = a.dot(b.cross(c));  // 6 x the signed volume of the tetrahedron (ref, a, b, c)
    const Eigen::Vector3d s = a + b + c;
    six_v += d;
    first += d * s;
    // The tetrahedron with one vertex at the reference: integral of x x^T = d/120 (sum v v^T + s s^T).
    second += d * (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose());
  }
  const double volume = six_v / 6.0;
  if (!(volume > 0.0) || !std::isfinite(volume)) {
    std::ostringstream msg;
    msg << "mesh encloses volume " << volume << " mm^3: mass properties need a closed, outward-oriented mesh";
    throw std::invalid_argument(msg.str());
  }
  const Eigen::Vector3d c_rel = first / 24.0 / volume;
  // Second moment about the centre (parallel axis), then inertia = trace(C) I - C.
  const Eigen::Matrix3d cov = second / 120.0 - volume * c_rel * c_rel.transpose();
  MassProperties out;
  out.volume = volume;
  out.center = ref + c_rel;
  out.inertia = cov.trace() * Eigen::Matrix3d::Identity() - cov;
  out.inertia = 0.5 * (out.inertia + out.inertia.transpose());
  return out;
}

double convexity_defect(const TriangleMesh& mesh) {
  double worst = 0.0;
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)).transpose();
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1)).transpose();
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2)).transpose();
    Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (!(len > 0.0)) continue;  // a degenerate face has no plane
    n /= len;
    const Eigen::VectorXd h = (mesh.vertices.rowwise() - a.transpose()) * n;
    worst = std::max(worst, h.maxCoeff());
  }
  return worst;
}

}  // namespace sqgrasp
