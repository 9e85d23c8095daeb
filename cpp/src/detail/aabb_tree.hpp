// A static AABB tree over a mesh's triangles: which triangles may lie within a box. Built once per
// object; queries are const and thread-safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

#include "sqgrasp/mesh.hpp"

namespace sqgrasp::detail {

class AabbTree {
 public:
  AabbTree() = default;
  explicit AabbTree(const TriangleMesh& mesh);
  /// Appends the indices of the triangles whose boxes overlap `box` to `out`.
  void query(const Eigen::AlignedBox3d& box, std::vector<int>& out) const;

 private:
  struct Node {
    Eigen::AlignedBox3d box;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int begin = 0, end = 0;     // leaf range in order_
  };
  int build(int begin, int end, std::vector<Eigen::Vector3d>& centers);
  std::vector<Node> nodes_;
  std::vector<int> order_;
  std::vector<Eigen::AlignedBox3d> boxes_;
};

}  // namespace sqgrasp::detail
