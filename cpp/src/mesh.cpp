#include "sqgrasp/mesh.hpp"

#include "detail/winding_tree.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <unordered_map>
#include <utility>
#include <vector>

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
  for (Eigen::Index i = 0; i < f.rows(); ++i)
    omega += detail::solid_angle(v.row(f(i, 0)).transpose() - p, v.row(f(i, 1)).transpose() - p,
                                 v.row(f(i, 2)).transpose() - p);
  return omega / (4.0 * 3.14159265358979323846);
}

double max_radius(const TriangleMesh& m, const Eigen::Vector3d& center) {
  double r2 = 0.0;
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
    r2 = std::max(r2, (m.vertices.row(i).transpose() - center).squaredNorm());
  return std::sqrt(r2);
}

namespace {

// Zero area relative to the face's size: the same rule check_mesh and prepare_surface use.
bool zero_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double scale = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), 1e-300});
  return (b - a).cross(c - a).norm() <= 1e-14 * scale;
}

std::uint64_t edge_key(std::uint64_t a, std::uint64_t b) { return (a << 32) | b; }

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(int n) : parent(static_cast<size_t>(n)) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(int a, int b) { parent[find(a)] = find(b); }
};

}  // namespace

MeshReport check_mesh(const TriangleMesh& m) {
  MeshReport r;
  const Eigen::Index V = m.vertices.rows();
  r.vertices = static_cast<int>(V);
  r.faces = static_cast<int>(m.faces.rows());
  r.finite = m.vertices.allFinite();
  if (m.faces.rows() == 0) {
    r.closed = false;
    return r;
  }
  // Directed edges (a -> b), sorted: a closed, consistently oriented mesh has each directed edge exactly
  // once and its reverse exactly once. (Sorting is ~3x faster than hashing them at 100k faces.)
  std::vector<std::uint64_t> directed;
  directed.reserve(static_cast<size_t>(m.faces.rows()) * 3);
  UnionFind pieces(static_cast<int>(V));
  std::vector<char> used(static_cast<size_t>(V), 0);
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
    if (zero_area(a, b, c)) ++r.degenerate_faces;
    const int idx[3] = {i0, i1, i2};
    for (int k = 0; k < 3; ++k) directed.push_back(edge_key(idx[k], idx[(k + 1) % 3]));
    pieces.join(i0, i1);
    pieces.join(i0, i2);
    used[i0] = used[i1] = used[i2] = 1;
  }
  std::sort(directed.begin(), directed.end());
  auto count_of = [&](std::uint64_t key) {
    const auto range = std::equal_range(directed.begin(), directed.end(), key);
    return static_cast<int>(range.second - range.first);
  };
  size_t undirected = 0;
  for (size_t i = 0; i < directed.size();) {
    const std::uint64_t k = directed[i];
    size_t j = i;
    while (j < directed.size() && directed[j] == k) ++j;
    const int n = static_cast<int>(j - i);
    i = j;
    const std::uint64_t a = k >> 32, b = k & 0xffffffffULL;
    const int rev = count_of(edge_key(b, a));
    if (n != 1) r.consistently_oriented = false;
    if (rev == 0) {
      r.closed = false;
    } else if (rev != n) {
      r.consistently_oriented = false;
    }
    if (a < b || rev == 0) {
      ++undirected;
      const int faces_on_edge = n + rev;
      if (faces_on_edge == 1) ++r.boundary_edges;
      if (faces_on_edge >= 3) ++r.nonmanifold_edges;
    }
  }
  for (Eigen::Index i = 0; i < V; ++i)
    if (used[i] && pieces.find(static_cast<int>(i)) == static_cast<int>(i)) ++r.components;
  r.signed_volume = signed_volume(m);
  r.euler_characteristic = static_cast<int>(V) - static_cast<int>(undirected) + static_cast<int>(m.faces.rows());
  return r;
}

Eigen::Vector3d volume_centroid(const TriangleMesh& m) {
  // Tetrahedra from a vertex of the mesh rather than the origin: a mesh far from the origin would
  // otherwise lose digits to cancellation.
  const Eigen::Vector3d o = m.vertices.rows() ? Eigen::Vector3d(m.vertices.row(0)) : Eigen::Vector3d::Zero();
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double v6 = 0.0;
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = Eigen::Vector3d(m.vertices.row(m.faces(f, 0))) - o;
    const Eigen::Vector3d b = Eigen::Vector3d(m.vertices.row(m.faces(f, 1))) - o;
    const Eigen::Vector3d c = Eigen::Vector3d(m.vertices.row(m.faces(f, 2))) - o;
    const double t = a.dot(b.cross(c));
    v6 += t;
    sum += t * (a + b + c) / 4.0;
  }
  return v6 != 0.0 ? Eigen::Vector3d(o + sum / v6) : o;
}

namespace {

// Vertices within `tol` of an earlier kept vertex map to it (a hash grid of cell `tol`, so only the
// 27 cells around a vertex need looking at). Returns the representative of each vertex.
std::vector<int> merge_close_vertices(const Vertices& v, double tol, int& merged) {
  const double cell = tol > 0.0 ? tol : 1.0;
  auto coord = [&](double x) { return static_cast<std::int64_t>(std::floor(x / cell)); };
  auto hash = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    return static_cast<std::uint64_t>(x) * 73856093ULL ^ static_cast<std::uint64_t>(y) * 19349663ULL ^
           static_cast<std::uint64_t>(z) * 83492791ULL;
  };
  std::unordered_multimap<std::uint64_t, int> grid;
  grid.reserve(static_cast<size_t>(v.rows()));
  std::vector<int> rep(static_cast<size_t>(v.rows()));
  merged = 0;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const Eigen::Vector3d p = v.row(i);
    const std::int64_t cx = coord(p.x()), cy = coord(p.y()), cz = coord(p.z());
    int found = -1;
    for (int dx = -1; dx <= 1 && found < 0; ++dx)
      for (int dy = -1; dy <= 1 && found < 0; ++dy)
        for (int dz = -1; dz <= 1 && found < 0; ++dz) {
          auto range = grid.equal_range(hash(cx + dx, cy + dy, cz + dz));
          for (auto it = range.first; it != range.second; ++it)
            if ((Eigen::Vector3d(v.row(it->second)) - p).norm() <= tol && (found < 0 || it->second < found))
              found = it->second;
        }
    if (found >= 0) {
      rep[i] = found;
      ++merged;
    } else {
      rep[i] = static_cast<int>(i);
      grid.emplace(hash(cx, cy, cz), static_cast<int>(i));
    }
  }
  return rep;
}

// Turns faces to agree across every edge shared by exactly two faces (breadth first from the lowest
// face of each piece), then turns each piece to face outward.
void orient_pieces(const Vertices& v, Faces& f) {
  const Eigen::Index F = f.rows();
  // (undirected edge, face) pairs, sorted: the faces around an edge are one equal range.
  auto undirected = [](int a, int b) { return edge_key(std::min(a, b), std::max(a, b)); };
  std::vector<std::pair<std::uint64_t, int>> edge_faces;
  edge_faces.reserve(static_cast<size_t>(F) * 3);
  for (Eigen::Index i = 0; i < F; ++i)
    for (int k = 0; k < 3; ++k) edge_faces.emplace_back(undirected(f(i, k), f(i, (k + 1) % 3)), static_cast<int>(i));
  std::sort(edge_faces.begin(), edge_faces.end());
  auto faces_around = [&](std::uint64_t key) {
    return std::equal_range(edge_faces.begin(), edge_faces.end(), std::make_pair(key, -1),
                            [](const auto& x, const auto& y) { return x.first < y.first; });
  };
  auto has_directed = [&](int face, int a, int b) {
    for (int k = 0; k < 3; ++k)
      if (f(face, k) == a && f(face, (k + 1) % 3) == b) return true;
    return false;
  };
  std::vector<char> seen(static_cast<size_t>(F), 0);
  std::vector<int> piece, queue;
  for (Eigen::Index start = 0; start < F; ++start) {
    if (seen[start]) continue;
    piece.clear();
    queue.assign(1, static_cast<int>(start));
    seen[start] = 1;
    for (size_t q = 0; q < queue.size(); ++q) {
      const int face = queue[q];
      piece.push_back(face);
      for (int k = 0; k < 3; ++k) {
        const int a = f(face, k), b = f(face, (k + 1) % 3);
        const auto around = faces_around(undirected(a, b));
        if (around.second - around.first != 2) continue;  // a rim or a non-manifold edge: no neighbour to agree with
        const int other = around.first->second == face ? (around.first + 1)->second : around.first->second;
        if (seen[other]) continue;
        if (has_directed(other, a, b)) std::swap(f(other, 1), f(other, 2));
        seen[other] = 1;
        queue.push_back(other);
      }
    }
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int face : piece)
      for (int k = 0; k < 3; ++k) c += Eigen::Vector3d(v.row(f(face, k)));
    c /= 3.0 * static_cast<double>(piece.size());
    double v6 = 0.0;
    for (int face : piece) {
      const Eigen::Vector3d a = Eigen::Vector3d(v.row(f(face, 0))) - c;
      const Eigen::Vector3d b = Eigen::Vector3d(v.row(f(face, 1))) - c;
      const Eigen::Vector3d d = Eigen::Vector3d(v.row(f(face, 2))) - c;
      v6 += a.dot(b.cross(d));
    }
    if (v6 < 0.0)
      for (int face : piece) std::swap(f(face, 1), f(face, 2));
  }
}

}  // namespace

TriangleMesh prepare_surface(const TriangleMesh& in, double tol, SurfaceRepairs* repairs) {
  const MeshReport r = check_mesh(in);
  if (!r.finite) throw std::invalid_argument("mesh vertices are not all finite (NaN or inf)");
  if (!r.indices_valid) throw std::invalid_argument("mesh face indices are out of range: allowed [0, V)");
  if (r.faces == 0) throw std::invalid_argument("mesh has no faces");
  SurfaceRepairs rep;
  if (r.ok()) {
    if (repairs) *repairs = rep;
    return in;
  }
  const Eigen::Index V = in.vertices.rows();
  if (tol < 0.0) {
    const double diag = V ? (in.vertices.colwise().maxCoeff() - in.vertices.colwise().minCoeff()).norm() : 0.0;
    tol = 1e-6 * diag;
  }
  if (!std::isfinite(tol)) throw std::invalid_argument("merge_tolerance must be finite (mm)");
  rep.merge_tolerance = tol;
  const std::vector<int> to = merge_close_vertices(in.vertices, tol, rep.merged_vertices);

  std::vector<Eigen::Vector3i> kept;
  kept.reserve(static_cast<size_t>(in.faces.rows()));
  for (Eigen::Index i = 0; i < in.faces.rows(); ++i) {
    const int a = to[in.faces(i, 0)], b = to[in.faces(i, 1)], c = to[in.faces(i, 2)];
    if (a == b || b == c || a == c ||
        zero_area(in.vertices.row(a).transpose(), in.vertices.row(b).transpose(), in.vertices.row(c).transpose())) {
      ++rep.dropped_faces;
      continue;
    }
    kept.emplace_back(a, b, c);
  }
  if (kept.empty())
    throw std::invalid_argument("mesh has no usable faces: all " + std::to_string(in.faces.rows()) +
                                " faces are degenerate (zero area or a repeated vertex)");
  // Keep the vertices faces use, in their original order.
  std::vector<int> index(static_cast<size_t>(V), -1);
  for (const auto& t : kept)
    for (int k = 0; k < 3; ++k) index[t[k]] = 0;
  TriangleMesh out;
  int n = 0;
  for (Eigen::Index i = 0; i < V; ++i)
    if (index[i] == 0) index[i] = n++;
  rep.unreferenced_vertices = static_cast<int>(V) - n - rep.merged_vertices;
  out.vertices.resize(n, 3);
  for (Eigen::Index i = 0; i < V; ++i)
    if (index[i] >= 0) out.vertices.row(index[i]) = in.vertices.row(i);
  out.faces.resize(static_cast<Eigen::Index>(kept.size()), 3);
  for (size_t i = 0; i < kept.size(); ++i)
    for (int k = 0; k < 3; ++k) out.faces(static_cast<Eigen::Index>(i), k) = index[kept[i][k]];
  const Faces before = out.faces;
  orient_pieces(out.vertices, out.faces);
  for (Eigen::Index i = 0; i < out.faces.rows(); ++i)
    if (out.faces(i, 1) != before(i, 1)) ++rep.flipped_faces;
  if (repairs) *repairs = rep;
  return out;
}

}  // namespace sqgrasp
