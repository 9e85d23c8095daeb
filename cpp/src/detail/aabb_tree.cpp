#include "detail/aabb_tree.hpp"

#include <algorithm>
#include <numeric>

namespace sqgrasp::detail {

AabbTree::AabbTree(const TriangleMesh& mesh) {
  const int n = static_cast<int>(mesh.faces.rows());
  boxes_.resize(n);
  std::vector<Eigen::Vector3d> centers(n);
  for (int f = 0; f < n; ++f) {
    Eigen::AlignedBox3d b;
    for (int k = 0; k < 3; ++k) b.extend(Eigen::Vector3d(mesh.vertices.row(mesh.faces(f, k))));
    boxes_[f] = b;
    centers[f] = b.center();
  }
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0);
  nodes_.reserve(2 * static_cast<size_t>(n) + 1);
  if (n > 0) build(0, n, centers);
}

int AabbTree::build(int begin, int end, std::vector<Eigen::Vector3d>& centers) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Eigen::AlignedBox3d box;
  for (int i = begin; i < end; ++i) box.extend(boxes_[order_[i]]);
  nodes_[id].box = box;
  if (end - begin <= 4) {
    nodes_[id].begin = begin;
    nodes_[id].end = end;
    return id;
  }
  int axis;
  box.sizes().maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [&](int a, int b) { return centers[a][axis] < centers[b][axis]; });
  const int left = build(begin, mid, centers);
  const int right = build(mid, end, centers);
  nodes_[id].left = left;
  nodes_[id].right = right;
  return id;
}

void AabbTree::query(const Eigen::AlignedBox3d& box, std::vector<int>& out) const {
  if (nodes_.empty()) return;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (!node.box.intersects(box)) continue;
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i)
        if (boxes_[order_[i]].intersects(box)) out.push_back(order_[i]);
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
}

}  // namespace sqgrasp::detail
