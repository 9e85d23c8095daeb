/// \file superquadric.hpp
/// \brief Superellipsoids of the paper's eq. (1), scaled to a given largest extent.
#pragma once

#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>

namespace sqgrasp {

/// \brief Signed power sign(x)|x|^e, the building block of eq. (1).
double spow(double x, double e);

/// \brief The superellipsoid r(eta, omega) of eq. (1) (design.md names: eta latitude, omega longitude),
/// scaled uniformly so that its largest extent is `extent` mm and centred at the origin.
///
/// Immutable once built; every query is in the scaled object frame (mm).
class Superquadric {
 public:
  /// \throws std::invalid_argument naming the parameter when 0 < e1, e2 <= 2, a > 0 or extent > 0 fails.
  Superquadric(double e1, double e2, const Eigen::Vector3d& a = Eigen::Vector3d::Ones(), double extent = 180.0);

  double e1() const { return e1_; }
  double e2() const { return e2_; }
  /// The unscaled axis lengths as given.
  const Eigen::Vector3d& a() const { return a_; }
  /// The scaled semi-axes (mm): a * extent / (2 max a).
  const Eigen::Vector3d& semi_axes() const { return axes_; }
  double extent() const { return extent_; }

  Eigen::Vector3d surface_point(double eta, double omega) const;
  /// Unit outward normal at r(eta, omega).
  Eigen::Vector3d normal(double eta, double omega) const;
  /// F of design.md: < 1 inside, 1 on the surface, > 1 outside.
  double inside_outside(const Eigen::Vector3d& x) const;
  /// The surface point in the direction u from the centre (F is homogeneous: F(t u) = t^(2/e1) F(u)).
  /// \throws std::invalid_argument when u is zero or not finite.
  Eigen::Vector3d ray_point(const Eigen::Vector3d& u) const;
  /// The paper's tessellation: an n x n (eta, omega) grid with merged poles and seam, outward.
  /// \throws std::invalid_argument when resolution < 4 (3 would be flat).
  TriangleMesh mesh(int resolution = 25) const;

 private:
  double e1_, e2_;
  Eigen::Vector3d a_, axes_;
  double extent_;
};

}  // namespace sqgrasp
