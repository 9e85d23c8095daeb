#include "sqgrasp/mesh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>

namespace sqgrasp {

std::string MeshReport::problem() const {
  if (!finite) return "vertices are not all finite";
  if (!indices_valid) return "face indices out of range";
  if (degenerate_faces > 0) return std::to_string(degenerate_faces) + " degenerate faces (repeated index or zero area)";
  if (!closed) return "not closed (some edge is not shared by exactly two faces)";
  if (!consistently_oriented) return "faces not consistently oriented";
  if (!(signed_volume > 0.0)) return "not outward oriented (signed volume " + std::to_string(signed_volume) + " <= 0)";
  return "";
}

double signed_volume(const TriangleMesh& m) {
  double v6 = 0.0;
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0));
    const Eigen::Vector3d b = m.vertices.row(m.faces(f, 1));
    const Eigen::Vector3d c = m.vertices.row(m.faces(f, 2));
    v6 += a.dot(b.cross(c));
  }
  return v6 / 6.0;
}

Eigen::Vector3d surface_centroid(const TriangleMesh& m) {
  // A triangle's area-weighted centroid integrates linear functions exactly, so the 7-point
  // Gauss rule GraspIt! uses gives the same value.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double area = 0.0;
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0));
    const Eigen::Vector3d b = m.vertices.row(m.faces(f, 1));
    const Eigen::Vector3d c = m.vertices.row(m.faces(f, 2));
    const double A = 0.5 * (b - a).cross(c - a).norm();
    sum += A * (a + b + c) / 3.0;
    area += A;
  }
  return area > 0.0 ? Eigen::Vector3d(sum / area) : Eigen::Vector3d::Zero();
}

double winding_number(const Vertices& v, const Faces& f, const Eigen::Vector3d& p) {
  double omega = 0.0;
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    const Eigen::Vector3d a = v.row(f(i, 0)).transpose() - p;
    const Eigen::Vector3d b = v.row(f(i, 1)).transpose() - p;
    const Eigen::Vector3d c = v.row(f(i, 2)).transpose() - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    omega += 2.0 * std::atan2(a.dot(b.cross(c)), la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return omega / (4.0 * 3.14159265358979323846);
}

double max_radius(const TriangleMesh& m, const Eigen::Vector3d& center) {
  double r2 = 0.0;
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
    r2 = std::max(r2, (m.vertices.row(i).transpose() - center).squaredNorm());
  return std::sqrt(r2);
}

MeshReport check_mesh(const TriangleMesh& m) {
  MeshReport r;
  const Eigen::Index V = m.vertices.rows();
  r.finite = m.vertices.allFinite();
  if (m.faces.rows() == 0) {
    r.closed = false;
    return r;
  }
  // Directed edge (a -> b) counts; a closed, consistently oriented mesh has each directed edge
  // exactly once and its reverse exactly once.
  std::unordered_map<std::uint64_t, int> directed;
  directed.reserve(static_cast<size_t>(m.faces.rows()) * 3);
  auto key = [](std::uint64_t a, std::uint64_t b) { return (a << 32) | b; };
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const int i0 = m.faces(f, 0), i1 = m.faces(f, 1), i2 = m.faces(f, 2);
    if (i0 < 0 || i1 < 0 || i2 < 0 || i0 >= V || i1 >= V || i2 >= V) {
      r.indices_valid = false;
      return r;
    }
    if (i0 == i1 || i1 == i2 || i0 == i2) {
      ++r.degenerate_faces;
      continue;
    }
    const Eigen::Vector3d a = m.vertices.row(i0), b = m.vertices.row(i1), c = m.vertices.row(i2);
    const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), 1e-300});
    if ((b - a).cross(c - a).norm() <= 1e-14 * scale) ++r.degenerate_faces;
    const int idx[3] = {i0, i1, i2};
    for (int k = 0; k < 3; ++k) ++directed[key(idx[k], idx[(k + 1) % 3])];
  }
  size_t undirected = 0;
  for (const auto& [k, n] : directed) {
    const std::uint64_t a = k >> 32, b = k & 0xffffffffULL;
    auto rev = directed.find(key(b, a));
    if (n != 1) r.consistently_oriented = false;
    if (rev == directed.end()) {
      r.closed = false;
    } else if (rev->second != n) {
      r.consistently_oriented = false;
    }
    if (a < b || rev == directed.end()) ++undirected;
  }
  r.signed_volume = signed_volume(m);
  r.euler_characteristic = static_cast<int>(V) - static_cast<int>(undirected) + static_cast<int>(m.faces.rows());
  return r;
}

}  // namespace sqgrasp
