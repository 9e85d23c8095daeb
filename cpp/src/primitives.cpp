#include "sqgrasp/primitives.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace sqgrasp {

namespace {
constexpr double kPi = 3.14159265358979323846;

double cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.x() * b.y() - a.y() * b.x(); }

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}
}  // namespace

Polygon2 convex_ccw(const Polygon2& polygon) {
  Polygon2 p;
  for (const auto& q : polygon) {
    if (!q.allFinite()) return {};
    if (p.empty() || (q - p.back()).norm() > 1e-9) p.push_back(q);
  }
  while (p.size() > 1 && (p.front() - p.back()).norm() <= 1e-9) p.pop_back();
  if (p.size() < 3) return {};
  double area2 = 0.0;
  for (size_t i = 0; i < p.size(); ++i) area2 += cross2(p[i], p[(i + 1) % p.size()]);
  if (area2 < 0.0) std::reverse(p.begin(), p.end());
  double scale = 0.0;
  for (const auto& q : p) scale = std::max(scale, q.cwiseAbs().maxCoeff());
  const double tol = 1e-12 * std::max(1.0, scale * scale);
  // Drop corners where the boundary goes straight on: they would give zero-area cap triangles.
  bool changed = true;
  while (changed && p.size() >= 3) {
    changed = false;
    for (size_t i = 0; i < p.size() && p.size() >= 3; ++i) {
      const auto& a = p[(i + p.size() - 1) % p.size()];
      const auto& b = p[i];
      const auto& c = p[(i + 1) % p.size()];
      if (std::abs(cross2(b - a, c - b)) <= tol && (b - a).dot(c - b) > 0.0) {
        p.erase(p.begin() + static_cast<long>(i));
        changed = true;
        break;
      }
    }
  }
  if (p.size() < 3) return {};
  // Convex and simple: every turn is to the left and the turns add up to one full revolution (a
  // pentagram also turns left everywhere, but twice round).
  double turning = 0.0;
  for (size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector2d e0 = p[(i + 1) % p.size()] - p[i];
    const Eigen::Vector2d e1 = p[(i + 2) % p.size()] - p[(i + 1) % p.size()];
    const double c = cross2(e0, e1);
    if (c <= tol) return {};
    turning += std::atan2(c, e0.dot(e1));
  }
  if (std::abs(turning - 2.0 * kPi) > 1e-6) return {};
  return p;
}

TriangleMesh prism_mesh(int axis, const Polygon2& polygon, double lo, double hi) {
  if (axis < 0 || axis > 2)
    throw std::invalid_argument("axis = " + std::to_string(axis) + " is out of range: allowed 0 (x), 1 (y), 2 (z)");
  if (!(std::isfinite(lo) && std::isfinite(hi) && lo < hi))
    throw std::invalid_argument("range = [" + num(lo) + ", " + num(hi) + "] is empty: allowed lo < hi, both finite");
  const Polygon2 p = convex_ccw(polygon);
  if (p.empty())
    throw std::invalid_argument("polygon (" + std::to_string(polygon.size()) +
                                " points) is not a convex polygon with non-zero area: allowed 3 or more corners, "
                                "all turning the same way, once round");
  const int n = static_cast<int>(p.size());
  const int iu = (axis + 1) % 3, iv = (axis + 2) % 3;
  TriangleMesh m;
  m.vertices.resize(2 * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 2; ++k) {
      const int r = i + k * n;
      m.vertices(r, axis) = k == 0 ? lo : hi;
      m.vertices(r, iu) = p[i].x();
      m.vertices(r, iv) = p[i].y();
    }
  }
  // u x v = axis, so the counter-clockwise polygon faces +axis: the top cap keeps its order, the
  // bottom one is reversed, and each side quad (b_i, b_i+1, t_i+1, t_i) faces out of the polygon.
  m.faces.resize(2 * (n - 2) + 2 * n, 3);
  int f = 0;
  for (int i = 1; i + 1 < n; ++i) {
    m.faces.row(f++) << n, n + i, n + i + 1;
    m.faces.row(f++) << 0, i + 1, i;
  }
  for (int i = 0; i < n; ++i) {
    const int j = (i + 1) % n;
    m.faces.row(f++) << i, j, n + j;
    m.faces.row(f++) << i, n + j, n + i;
  }
  return m;
}

TriangleMesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  for (int k = 0; k < 3; ++k) {
    if (!(std::isfinite(lo[k]) && std::isfinite(hi[k]) && lo[k] < hi[k])) {
      const char* names = "xyz";
      throw std::invalid_argument(std::string("box ") + names[k] + " range = [" + num(lo[k]) + ", " + num(hi[k]) +
                                  "] is empty: allowed min < max, both finite");
    }
  }
  const Polygon2 rect = {{lo.x(), lo.y()}, {hi.x(), lo.y()}, {hi.x(), hi.y()}, {lo.x(), hi.y()}};
  return prism_mesh(2, rect, lo.z(), hi.z());
}

Polygon2 regular_polygon(const Eigen::Vector2d& center, double radius, int segments) {
  if (!(radius > 0.0 && std::isfinite(radius)))
    throw std::invalid_argument("radius = " + num(radius) + " is out of range: allowed 0 < radius < inf (mm)");
  if (segments < 3 || segments > 1024)
    throw std::invalid_argument("segments = " + std::to_string(segments) +
                                " is out of range: allowed 3 <= segments <= 1024");
  if (!center.allFinite()) throw std::invalid_argument("center must be finite");
  Polygon2 p(static_cast<size_t>(segments));
  for (int i = 0; i < segments; ++i) {
    const double t = 2.0 * kPi * i / segments;
    p[i] = center + radius * Eigen::Vector2d(std::cos(t), std::sin(t));
  }
  return p;
}

Polygon2 clip_polygon(const Polygon2& polygon, double umin, double umax, double vmin, double vmax) {
  // Sutherland-Hodgman against each finite side; a convex polygon stays convex.
  Polygon2 p = polygon;
  auto clip = [&p](int coord, double bound, double sign) {
    if (!std::isfinite(bound) || p.empty()) return;
    Polygon2 out;
    const size_t n = p.size();
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d& a = p[i];
      const Eigen::Vector2d& b = p[(i + 1) % n];
      const double da = sign * (bound - a[coord]), db = sign * (bound - b[coord]);  // >= 0 inside
      if (da >= 0.0) out.push_back(a);
      if ((da >= 0.0) != (db >= 0.0)) {
        Eigen::Vector2d x = a + (b - a) * (da / (da - db));
        x[coord] = bound;  // exactly on the cut, so the cut face is flat to the last bit
        out.push_back(x);
      }
    }
    p.swap(out);
  };
  clip(0, umax, 1.0);
  clip(0, umin, -1.0);
  clip(1, vmax, 1.0);
  clip(1, vmin, -1.0);
  return p;
}

TriangleMesh concatenate(const std::vector<TriangleMesh>& meshes) {
  Eigen::Index nv = 0, nf = 0;
  for (const auto& m : meshes) {
    nv += m.vertices.rows();
    nf += m.faces.rows();
  }
  TriangleMesh out;
  out.vertices.resize(nv, 3);
  out.faces.resize(nf, 3);
  Eigen::Index v = 0, f = 0;
  for (const auto& m : meshes) {
    out.vertices.middleRows(v, m.vertices.rows()) = m.vertices;
    out.faces.middleRows(f, m.faces.rows()) = m.faces.array() + static_cast<int>(v);
    v += m.vertices.rows();
    f += m.faces.rows();
  }
  return out;
}

bool is_convex(const TriangleMesh& mesh, double tol) {
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double len = n.norm();
    if (!(len > 0.0)) return false;
    for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
      if (n.dot(mesh.vertices.row(i).transpose() - a) / len > tol) return false;
  }
  return mesh.faces.rows() > 0;
}

TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Isometry3d& pose) {
  TriangleMesh out = mesh;
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i)
    out.vertices.row(i) = (pose * mesh.vertices.row(i).transpose()).transpose();
  return out;
}

}  // namespace sqgrasp
