/// \file superquadric.hpp
/// \brief Superellipsoids of the paper's eq. (1), scaled to a given largest extent, optionally tapered and bent.
#pragma once

#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sqgrasp {

/// \brief Signed power sign(x)|x|^e, the building block of eq. (1).
double spow(double x, double e);

/// \brief Solina & Bajcsy's global deformations (TPAMI 1990) of a superquadric, in its own frame before its
/// pose: tapering along z, then bending of the z axis.
///
/// Tapering scales x by 1 + kx z / a3 and y by 1 + ky z / a3 (-1 <= kx, ky <= 1: at +-1 one end narrows to a
/// line). Bending turns the z axis into a circular arc of curvature k (radius 1/k, k >= 0) in the plane
/// through z at angle alpha from own x toward own y, curving toward (cos alpha, sin alpha); a point's offset
/// r = x cos alpha + y sin alpha in that plane stays its distance from the arc, its z the arc length. A
/// deformation with kx = ky = k = 0 is none: the superquadric computes exactly as an undeformed one.
struct Deformation {
  double kx = 0.0, ky = 0.0;  ///< tapering factors
  double k = 0.0;             ///< bending curvature (1/mm)
  double alpha = 0.0;         ///< angle of the bending plane about own z (radians)
  bool none() const { return kx == 0.0 && ky == 0.0 && k == 0.0; }
};

/// \brief The superellipsoid r(eta, omega) of eq. (1) (design.md names: eta latitude, omega longitude).
///
/// Two forms: the paper's (axis proportions `a`, scaled uniformly so that the largest extent is `extent` mm,
/// centred at the origin, identity pose), and the general one (`with_axes`: semi-axes a1, a2, a3 in mm and a
/// rigid pose from the superquadric's own frame to the world frame). Immutable once built; every query
/// takes and returns world-frame points and directions (mm); with the identity pose the world frame is the
/// superquadric's own and no transform is applied, so the paper's form is computed exactly as before.
class Superquadric {
 public:
  /// \throws std::invalid_argument naming the parameter when 0 < e1, e2 <= 2, a > 0 or extent > 0 fails.
  Superquadric(double e1, double e2, const Eigen::Vector3d& a = Eigen::Vector3d::Ones(), double extent = 180.0);
  /// The general form: semi-axes (mm, each > 0 and finite; the surface spans [-a_i, a_i] along own axis i)
  /// and `pose`, own frame -> world. Same arithmetic as the paper's form when semi_axes are equal.
  /// \throws std::invalid_argument naming the parameter on a bad exponent, axis or a non-rigid pose.
  static Superquadric with_axes(double e1, double e2, const Eigen::Vector3d& semi_axes,
                                const Eigen::Isometry3d& pose = Eigen::Isometry3d::Identity());

  double e1() const { return e1_; }
  double e2() const { return e2_; }
  /// The unscaled axis lengths as given.
  const Eigen::Vector3d& a() const { return a_; }
  /// The scaled semi-axes (mm): a * extent / (2 max a).
  const Eigen::Vector3d& semi_axes() const { return axes_; }
  double extent() const { return extent_; }
  /// Own frame -> world (identity for the paper's form).
  const Eigen::Isometry3d& pose() const { return pose_; }
  /// False when the pose is the identity (queries skip the transform).
  bool posed() const { return posed_; }
  /// This superquadric tapered and bent by `d` (replacing any deformation it had).
  /// \throws std::invalid_argument naming the parameter: kx, ky outside [-1, 1], k < 0, a non-finite value,
  /// or a bend that folds the solid onto itself: allowed k (a1 (1 + |kx|) |cos alpha| + a2 (1 + |ky|)
  /// |sin alpha|) < 1 (the radius of curvature exceeds the tapered cross-section's reach toward it) and
  /// k a3 < pi (the bent ends do not meet).
  Superquadric deformed(const Deformation& d) const;
  const Deformation& deformation() const { return deformation_; }
  /// True when tapered or bent.
  bool is_deformed() const { return deformed_; }

  Eigen::Vector3d surface_point(double eta, double omega) const;
  /// Unit outward normal at r(eta, omega).
  Eigen::Vector3d normal(double eta, double omega) const;
  /// F of design.md: < 1 inside, 1 on the surface, > 1 outside.
  double inside_outside(const Eigen::Vector3d& x) const;
  /// The surface point in the direction u (world frame) from the centre (F is homogeneous: F(t u) = t^(2/e1) F(u)).
  /// \throws std::invalid_argument when u is zero or not finite, or the superquadric is deformed (a bent
  /// surface need not cross a ray from its centre once; `project` is the deformed counterpart).
  Eigen::Vector3d ray_point(const Eigen::Vector3d& u) const;
  /// The world point x carried to the undeformed superquadric's own frame (pose, then the deformation undone).
  Eigen::Vector3d undeformed_local(const Eigen::Vector3d& x) const;
  /// The surface point on the same superquadric "radius" as x: undeform, move along the ray from the centre
  /// onto the undeformed surface, deform again. Equal to ray_point(x - centre) without a deformation.
  /// \throws std::invalid_argument when x is not finite or maps to the centre.
  Eigen::Vector3d project(const Eigen::Vector3d& x) const;
  /// The paper's tessellation: an n x n (eta, omega) grid with merged poles and seam, outward.
  /// \throws std::invalid_argument when resolution < 4 (3 would be flat).
  TriangleMesh mesh(int resolution = 25) const;

 private:
  Eigen::Vector3d local_surface_point(double eta, double omega) const;
  double local_inside_outside(const Eigen::Vector3d& x) const;
  Eigen::Vector3d local_ray_point(const Eigen::Vector3d& d) const;

  double e1_, e2_;
  Eigen::Vector3d a_, axes_;
  double extent_;
  Eigen::Isometry3d pose_ = Eigen::Isometry3d::Identity();
  bool posed_ = false;
  Deformation deformation_;
  bool deformed_ = false;
};

/// \brief Checks that `pose` is a rigid transform (finite, last row (0, 0, 0, 1), rotation orthonormal to
/// 1e-9 with determinant +1). \throws std::invalid_argument naming `name` and what is allowed.
void require_rigid(const Eigen::Matrix4d& pose, const char* name = "pose");

}  // namespace sqgrasp
