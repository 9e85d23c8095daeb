#include "sqgrasp/superquadric.hpp"

#include "detail/deformation.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sqgrasp {

namespace {
constexpr double kPi = 3.14159265358979323846;

void require(bool ok, const char* name, double value, const char* allowed) {
  if (ok) return;
  std::ostringstream s;
  s << name << " = " << value << " is out of range: allowed " << allowed;
  throw std::invalid_argument(s.str());
}

detail::DeformationMap deformation_map(const Deformation& d, double a3) {
  return {d.kx, d.ky, a3, d.k, std::cos(d.alpha), std::sin(d.alpha)};
}
}  // namespace

double spow(double x, double e) {
  if (x == 0.0) return 0.0;
  return std::copysign(std::pow(std::abs(x), e), x);
}

Superquadric::Superquadric(double e1, double e2, const Eigen::Vector3d& a, double extent)
    : e1_(e1), e2_(e2), a_(a), extent_(extent) {
  // NaN fails every comparison, so these also reject NaN.
  require(e1 > 0.0 && e1 <= 2.0, "e1", e1, "0 < e1 <= 2");
  require(e2 > 0.0 && e2 <= 2.0, "e2", e2, "0 < e2 <= 2");
  for (int i = 0; i < 3; ++i) {
    const char* names[3] = {"a1", "a2", "a3"};
    require(a[i] > 0.0 && std::isfinite(a[i]), names[i], a[i], "0 < a < inf");
  }
  require(extent > 0.0 && std::isfinite(extent), "extent", extent, "0 < extent < inf (mm)");
  // max |x| on the surface is exactly a1 (|cos|^e <= 1), so the extent along axis i is 2 a_i.
  axes_ = a * (extent / (2.0 * a.maxCoeff()));
}

void require_rigid(const Eigen::Matrix4d& pose, const char* name) {
  std::ostringstream s;
  s << name << " must be a rigid 4x4 transform (finite, last row (0, 0, 0, 1), rotation orthonormal with "
    << "determinant +1): ";
  if (!pose.allFinite()) {
    s << "got a non-finite entry";
    throw std::invalid_argument(s.str());
  }
  if ((pose.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 0.0) {
    s << "got last row " << pose.row(3);
    throw std::invalid_argument(s.str());
  }
  const Eigen::Matrix3d r = pose.topLeftCorner<3, 3>();
  const double off = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (off > 1e-9) {
    s << "got |R^T R - I| = " << off << " (allowed <= 1e-9)";
    throw std::invalid_argument(s.str());
  }
  if (r.determinant() <= 0.0) {
    s << "got det R = " << r.determinant() << " (a reflection)";
    throw std::invalid_argument(s.str());
  }
}

Superquadric Superquadric::with_axes(double e1, double e2, const Eigen::Vector3d& semi_axes,
                                     const Eigen::Isometry3d& pose) {
  for (int i = 0; i < 3; ++i) {
    const char* names[3] = {"semi_axes[0]", "semi_axes[1]", "semi_axes[2]"};
    require(semi_axes[i] > 0.0 && semi_axes[i] < 1e300, names[i], semi_axes[i], "0 < axis < 1e300 (mm)");
  }
  require_rigid(pose.matrix());
  // extent = 2 max a makes the scale factor extent / (2 max a) exactly 1, so semi_axes() == semi_axes.
  Superquadric s(e1, e2, semi_axes, 2.0 * semi_axes.maxCoeff());
  s.pose_ = pose;
  s.posed_ = !pose.matrix().isIdentity(0.0);
  return s;
}

Eigen::Vector3d Superquadric::surface_point(double eta, double omega) const {
  const Eigen::Vector3d p = local_surface_point(eta, omega);
  return posed_ ? Eigen::Vector3d(pose_ * p) : p;
}

Eigen::Vector3d Superquadric::local_surface_point(double eta, double omega) const {
  const double ce = std::cos(eta), se = std::sin(eta), cw = std::cos(omega), sw = std::sin(omega);
  const double c1 = spow(ce, e1_);
  const Eigen::Vector3d p(axes_[0] * c1 * spow(cw, e2_), axes_[1] * c1 * spow(sw, e2_), axes_[2] * spow(se, e1_));
  return deformed_ ? detail::deform(deformation_map(deformation_, axes_[2]), p) : p;
}

Eigen::Vector3d Superquadric::normal(double eta, double omega) const {
  const double ce = std::cos(eta), se = std::sin(eta), cw = std::cos(omega), sw = std::sin(omega);
  const double c1 = spow(ce, 2.0 - e1_);
  Eigen::Vector3d n(c1 * spow(cw, 2.0 - e2_) / axes_[0], c1 * spow(sw, 2.0 - e2_) / axes_[1],
                    spow(se, 2.0 - e1_) / axes_[2]);
  if (deformed_) {
    // Normals map by the cofactor matrix of the deformation's Jacobian J (det J J^-T: tangents map by J,
    // and det J > 0 wherever the deformed solid is valid, so outward stays outward).
    const detail::DeformationMap d = deformation_map(deformation_, axes_[2]);
    const double c = spow(ce, e1_);
    const Eigen::Matrix3d j = detail::deform_jacobian(
        d, Eigen::Vector3d(axes_[0] * c * spow(cw, e2_), axes_[1] * c * spow(sw, e2_), axes_[2] * spow(se, e1_)));
    n = n[0] * j.col(1).cross(j.col(2)) + n[1] * j.col(2).cross(j.col(0)) + n[2] * j.col(0).cross(j.col(1));
  }
  const double len = n.norm();
  if (!(len > 0.0) || !std::isfinite(len)) {
    // Only reachable on the sharp edges of e = 2 shapes and at the line end of a taper by +-1; the
    // direction of the (bent) axis is the limit there.
    Eigen::Vector3d pole(0.0, 0.0, se >= 0.0 ? 1.0 : -1.0);
    if (deformed_) {
      const detail::DeformationMap d = deformation_map(deformation_, axes_[2]);
      pole = (detail::deform_jacobian(d, Eigen::Vector3d(0.0, 0.0, axes_[2] * spow(se, e1_))) * pole).normalized();
    }
    return posed_ ? Eigen::Vector3d(pose_.linear() * pole) : pole;
  }
  return posed_ ? Eigen::Vector3d(pose_.linear() * (n / len)) : Eigen::Vector3d(n / len);
}

double Superquadric::inside_outside(const Eigen::Vector3d& x) const {
  if (deformed_) return local_inside_outside(undeformed_local(x));
  return posed_ ? local_inside_outside(pose_.inverse(Eigen::Isometry) * x) : local_inside_outside(x);
}

Eigen::Vector3d Superquadric::undeformed_local(const Eigen::Vector3d& x) const {
  const Eigen::Vector3d p = posed_ ? Eigen::Vector3d(pose_.inverse(Eigen::Isometry) * x) : x;
  return deformed_ ? detail::undeform(deformation_map(deformation_, axes_[2]), p) : p;
}

double Superquadric::local_inside_outside(const Eigen::Vector3d& x) const {
  const double px = std::pow(std::abs(x[0] / axes_[0]), 2.0 / e2_);
  const double py = std::pow(std::abs(x[1] / axes_[1]), 2.0 / e2_);
  const double pz = std::pow(std::abs(x[2] / axes_[2]), 2.0 / e1_);
  return std::pow(px + py, e2_ / e1_) + pz;
}

Eigen::Vector3d Superquadric::ray_point(const Eigen::Vector3d& u) const {
  if (!u.allFinite() || u.squaredNorm() == 0.0) {
    throw std::invalid_argument("u must be a finite, non-zero direction");
  }
  if (deformed_) {
    throw std::invalid_argument(
        "ray_point needs an undeformed superquadric (a tapered or bent surface need not "
        "cross a ray from its centre once): use project");
  }
  // Work with the unit direction so that F(u) stays well scaled.
  const Eigen::Vector3d d = posed_ ? Eigen::Vector3d(pose_.linear().transpose() * u.normalized()) : u.normalized();
  const Eigen::Vector3d p = local_ray_point(d);
  return posed_ ? Eigen::Vector3d(pose_ * p) : p;
}

Eigen::Vector3d Superquadric::local_ray_point(const Eigen::Vector3d& d) const {
  return d * std::pow(local_inside_outside(d), -e1_ / 2.0);
}

Eigen::Vector3d Superquadric::project(const Eigen::Vector3d& x) const {
  if (!x.allFinite()) throw std::invalid_argument("x must be finite");
  if (!deformed_) {
    const Eigen::Vector3d u = x - pose_.translation();
    if (u.squaredNorm() == 0.0) throw std::invalid_argument("x must not be the centre (no ray to project along)");
    return ray_point(u);
  }
  const Eigen::Vector3d p = undeformed_local(x);
  if (!p.allFinite() || p.squaredNorm() == 0.0) {
    throw std::invalid_argument("x must not map to the centre (no ray to project along)");
  }
  const double len = p.norm();
  const Eigen::Vector3d q = detail::deform(deformation_map(deformation_, axes_[2]), local_ray_point(p / len));
  return posed_ ? Eigen::Vector3d(pose_ * q) : q;
}

Superquadric Superquadric::deformed(const Deformation& d) const {
  require(d.kx >= -1.0 && d.kx <= 1.0, "taper kx", d.kx, "-1 <= kx <= 1");
  require(d.ky >= -1.0 && d.ky <= 1.0, "taper ky", d.ky, "-1 <= ky <= 1");
  require(d.k >= 0.0 && std::isfinite(d.k), "bend k", d.k, "0 <= k < inf (curvature, 1/mm)");
  require(std::isfinite(d.alpha), "bend alpha", d.alpha, "a finite angle (radians)");
  const double reach = axes_[0] * (1.0 + std::abs(d.kx)) * std::abs(std::cos(d.alpha)) +
                       axes_[1] * (1.0 + std::abs(d.ky)) * std::abs(std::sin(d.alpha));
  if (!(d.k * reach < 1.0) || !(d.k * axes_[2] < kPi)) {
    std::ostringstream s;
    s << "bend k = " << d.k << " is too large for this superquadric (semi-axes " << axes_.transpose() << " mm, taper "
      << d.kx << ", " << d.ky << ", alpha " << d.alpha
      << "): allowed k (a1 (1 + |kx|) |cos alpha| + a2 (1 + |ky|) |sin alpha|) < 1, here k < " << 1.0 / reach
      << " (the radius of curvature must exceed the cross-section), and k a3 < pi, here k < " << kPi / axes_[2]
      << " (the bent ends must not meet)";
    throw std::invalid_argument(s.str());
  }
  Superquadric s = *this;
  s.deformation_ = d;
  s.deformed_ = !d.none();
  return s;
}

TriangleMesh Superquadric::mesh(int resolution) const {
  if (resolution < 4) {
    throw std::invalid_argument("resolution = " + std::to_string(resolution) +
                                " is out of range: allowed resolution >= 4 (3 gives a flat, zero-volume mesh)");
  }
  const int n = resolution;
  const int cols = n - 1;   // omega = pi merges into omega = -pi
  const int rings = n - 2;  // the two pole rows become one vertex each
  TriangleMesh m;
  m.vertices.resize(2 + rings * cols, 3);
  m.faces.resize(2 * cols * (rings - 1) + 2 * cols, 3);
  auto eta_at = [&](int i) { return -kPi / 2 + kPi * i / (n - 1); };
  auto omega_at = [&](int j) { return -kPi + 2 * kPi * j / (n - 1); };
  // surface_point applies the pose (nothing for the identity); a rigid pose keeps the faces outward.
  m.vertices.row(0) = surface_point(-kPi / 2, -kPi);
  for (int i = 1; i <= rings; ++i)
    for (int j = 0; j < cols; ++j) m.vertices.row(1 + (i - 1) * cols + j) = surface_point(eta_at(i), omega_at(j));
  const int north = 1 + rings * cols;
  m.vertices.row(north) = surface_point(kPi / 2, -kPi);
  auto vid = [&](int ring, int j) { return 1 + ring * cols + (j % cols); };
  int f = 0;
  // Orientation: omega increases counter-clockwise seen from +z, eta increases upward, so
  // (ring, j) -> (ring, j+1) -> (ring+1, j) runs counter-clockwise seen from outside.
  for (int j = 0; j < cols; ++j) m.faces.row(f++) << 0, vid(0, j + 1), vid(0, j);
  for (int r = 0; r + 1 < rings; ++r) {
    for (int j = 0; j < cols; ++j) {
      m.faces.row(f++) << vid(r, j), vid(r, j + 1), vid(r + 1, j + 1);
      m.faces.row(f++) << vid(r, j), vid(r + 1, j + 1), vid(r + 1, j);
    }
  }
  for (int j = 0; j < cols; ++j) m.faces.row(f++) << vid(rings - 1, j), vid(rings - 1, j + 1), north;
  return m;
}

}  // namespace sqgrasp
