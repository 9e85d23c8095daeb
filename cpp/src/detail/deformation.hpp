/// \file deformation.hpp
/// \brief Solina & Bajcsy's global deformations (TPAMI 1990, section III) of a superquadric in its own
/// frame: linear tapering along z, then circular bending of the z axis in the plane at angle alpha about z.
/// Inline, because the fit evaluates them once per point per residual.
///
/// Tapering: X = (1 + kx z / a3) x, Y = (1 + ky z / a3) y, Z = z. Bending with curvature k (radius 1/k)
/// toward the direction (cos alpha, sin alpha): with r = x cos alpha + y sin alpha the point's offset in the
/// bending plane and gamma = k z, the point moves to the arc of radius 1/k - r about the centre of
/// curvature: R = 1/k - cos(gamma) (1/k - r), X = x + cos(alpha) (R - r), Y = y + sin(alpha) (R - r),
/// Z = sin(gamma) (1/k - r). Written here with (1 - k r) and (1 - cos gamma) / k = 2 sin^2(gamma / 2) / k so
/// that nothing divides by a small k twice (k -> 0 tends to the identity without cancellation).
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>

namespace sqgrasp::detail {

/// The four deformation parameters with the bending direction as (cos, sin); `k == 0` bends nothing.
struct DeformationMap {
  double kx = 0.0, ky = 0.0;  // tapering factors, |k| <= 1
  double a3 = 1.0;            // the semi-axis along z that tapering is relative to
  double k = 0.0;             // bending curvature (1 / length), >= 0
  double ca = 1.0, sa = 0.0;  // cos alpha, sin alpha
};

inline Eigen::Vector3d taper(const DeformationMap& d, const Eigen::Vector3d& p) {
  const double s = p[2] / d.a3;
  return {(1.0 + d.kx * s) * p[0], (1.0 + d.ky * s) * p[1], p[2]};
}

// A scale factor at or below zero (only beyond |z| >= a3 / |k|, i.e. outside the solid) is held at a tiny
// positive value so that such a point maps far outside instead of flipping to the other side.
inline Eigen::Vector3d untaper(const DeformationMap& d, const Eigen::Vector3d& q) {
  constexpr double kTiny = 1e-12;
  const double s = q[2] / d.a3;
  const double fx = std::max(1.0 + d.kx * s, kTiny), fy = std::max(1.0 + d.ky * s, kTiny);
  return {q[0] / fx, q[1] / fy, q[2]};
}

inline Eigen::Vector3d bend(const DeformationMap& d, const Eigen::Vector3d& p) {
  if (d.k == 0.0) return p;
  const double r = p[0] * d.ca + p[1] * d.sa;
  const double g = d.k * p[2];
  const double h = std::sin(0.5 * g);
  const double rho = 1.0 - d.k * r;              // k (1/k - r)
  const double shift = rho * 2.0 * h * h / d.k;  // R - r
  return {p[0] + d.ca * shift, p[1] + d.sa * shift, rho * std::sin(g) / d.k};
}

// The inverse of `bend`: the distance q from the axis of curvature gives 1/k - r, the angle about it gamma.
inline Eigen::Vector3d unbend(const DeformationMap& d, const Eigen::Vector3d& p) {
  if (d.k == 0.0) return p;
  const double R = p[0] * d.ca + p[1] * d.sa;
  const double c = 1.0 - d.k * R, s = d.k * p[2];  // k (1/k - R), k Z
  const double q = std::hypot(c, s);               // k (1/k - r)
  // R - r = (q - c) / k; on the bending side of the axis (c > 0) as s^2 / (k (q + c)), free of cancellation.
  const double shift = c > 0.0 ? (s * s) / (d.k * (q + c)) : (q - c) / d.k;
  return {p[0] - d.ca * shift, p[1] - d.sa * shift, std::atan2(s, c) / d.k};
}

inline Eigen::Vector3d deform(const DeformationMap& d, const Eigen::Vector3d& p) { return bend(d, taper(d, p)); }
inline Eigen::Vector3d undeform(const DeformationMap& d, const Eigen::Vector3d& q) { return untaper(d, unbend(d, q)); }

/// The Jacobian of `deform` at the undeformed point p (columns: d/dx, d/dy, d/dz).
inline Eigen::Matrix3d deform_jacobian(const DeformationMap& d, const Eigen::Vector3d& p) {
  const double s = p[2] / d.a3;
  Eigen::Matrix3d jt;
  jt << 1.0 + d.kx * s, 0.0, d.kx * p[0] / d.a3, 0.0, 1.0 + d.ky * s, d.ky * p[1] / d.a3, 0.0, 0.0, 1.0;
  if (d.k == 0.0) return jt;
  const Eigen::Vector3d t = taper(d, p);
  const double g = d.k * t[2], cg = std::cos(g), sg = std::sin(g);
  const double u = 1.0 - cg, rho = 1.0 - d.k * (t[0] * d.ca + t[1] * d.sa);
  Eigen::Matrix3d jb;
  jb << 1.0 - d.ca * d.ca * u, -d.ca * d.sa * u, d.ca * rho * sg,  //
      -d.sa * d.ca * u, 1.0 - d.sa * d.sa * u, d.sa * rho * sg,    //
      -d.ca * sg, -d.sa * sg, rho * cg;
  return jb * jt;
}

}  // namespace sqgrasp::detail
