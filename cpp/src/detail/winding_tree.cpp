#include "detail/winding_tree.hpp"

#include <algorithm>
#include <numeric>

namespace sqgrasp::detail {

namespace {
constexpr int kLeafFaces = 8;

// Sums edges with the same vertices; edges whose directions cancel (shared by two faces that agree)
// vanish, leaving the cluster's boundary as a chain.
void combine(std::vector<std::pair<std::uint64_t, int>>& edges) {
  std::sort(edges.begin(), edges.end());
  size_t out = 0;
  for (size_t i = 0; i < edges.size();) {
    std::uint64_t key = edges[i].first;
    int sum = 0;
    for (; i < edges.size() && edges[i].first == key; ++i) sum += edges[i].second;
    if (sum != 0) edges[out++] = {key, sum};
  }
  edges.resize(out);
}
}  // namespace

WindingTree::WindingTree(const TriangleMesh& mesh) : vertices_(mesh.vertices), faces_(mesh.faces) {
  const int n = static_cast<int>(faces_.rows());
  std::vector<Eigen::Vector3d> centers(n);
  for (int f = 0; f < n; ++f)
    centers[f] = (Eigen::Vector3d(vertices_.row(faces_(f, 0))) + Eigen::Vector3d(vertices_.row(faces_(f, 1))) +
                  Eigen::Vector3d(vertices_.row(faces_(f, 2)))) /
                 3.0;
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.reserve(2 * static_cast<size_t>(n) / kLeafFaces + 2);
  std::vector<Edge> boundary;
  if (n > 0) build(0, n, centers, boundary);
}

int WindingTree::build(int begin, int end, const std::vector<Eigen::Vector3d>& centers, std::vector<Edge>& boundary) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::AlignedBox3d box;
  for (int i = begin; i < end; ++i)
    for (int k = 0; k < 3; ++k) box.extend(Eigen::Vector3d(vertices_.row(faces_(order_[i], k))));
  std::vector<std::pair<std::uint64_t, int>> keyed;
  if (end - begin <= kLeafFaces) {
    nodes_[id].begin = begin;
    nodes_[id].end = end;
    for (int i = begin; i < end; ++i)
      for (int k = 0; k < 3; ++k) {
        const int a = faces_(order_[i], k), b = faces_(order_[i], (k + 1) % 3);
        const std::uint64_t lo = static_cast<std::uint32_t>(std::min(a, b)),
                            hi = static_cast<std::uint32_t>(std::max(a, b));
        keyed.emplace_back((lo << 32) | hi, a < b ? 1 : -1);
      }
  } else {
    int axis;
    box.sizes().maxCoeff(&axis);
    const int mid = (begin + end) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int a, int b) { return centers[a][axis] < centers[b][axis]; });
    std::vector<Edge> left_boundary, right_boundary;
    const int left = build(begin, mid, centers, left_boundary);
    const int right = build(mid, end, centers, right_boundary);
    nodes_[id].left = left;
    nodes_[id].right = right;
    for (const auto* side : {&left_boundary, &right_boundary})
      for (const Edge& e : *side)
        keyed.emplace_back((static_cast<std::uint64_t>(e.lo) << 32) | static_cast<std::uint32_t>(e.hi), e.multiple);
  }
  combine(keyed);
  boundary.clear();
  for (const auto& [key, m] : keyed)
    boundary.push_back({static_cast<int>(key >> 32), static_cast<int>(key & 0xffffffffU), m});
  Node& node = nodes_[id];
  node.edges_begin = static_cast<int>(edges_.size());
  edges_.insert(edges_.end(), boundary.begin(), boundary.end());
  node.edges_end = static_cast<int>(edges_.size());
  node.fan_center = box.center();
  const double margin = 1e-6 * box.diagonal().norm() + 1e-12;
  box.min().array() -= margin;
  box.max().array() += margin;
  node.box = box;
  return id;
}

double WindingTree::winding_number(const Eigen::Vector3d& p) const {
  if (nodes_.empty()) return 0.0;
  double omega = 0.0;
  // Depth-first: the stack holds at most one pending sibling per level of a median-split tree.
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (!node.box.contains(p)) {
      const Eigen::Vector3d c = node.fan_center - p;
      for (int i = node.edges_begin; i < node.edges_end; ++i) {
        const Edge& e = edges_[i];
        omega += e.multiple *
                 solid_angle(c, Eigen::Vector3d(vertices_.row(e.lo)) - p, Eigen::Vector3d(vertices_.row(e.hi)) - p);
      }
    } else if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const int f = order_[i];
        omega += solid_angle(Eigen::Vector3d(vertices_.row(faces_(f, 0))) - p,
                             Eigen::Vector3d(vertices_.row(faces_(f, 1))) - p,
                             Eigen::Vector3d(vertices_.row(faces_(f, 2))) - p);
      }
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  return omega / (4.0 * 3.14159265358979323846);
}

}  // namespace sqgrasp::detail
