// The generalised winding number of a mesh (Jacobson et al. 2013) at the cost of a tree walk instead
// of a sum over every face. A cluster of faces P seen from a point outside its bounding box has the
// same winding number as any surface Q with the same boundary inside that box (P - Q is closed and
// does not enclose the point), so a far cluster is replaced by a fan from its box centre to its
// boundary edges: exact, not an approximation, and free for a closed cluster (no boundary).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>
#include <cstdint>
#include <vector>

#include "sqgrasp/mesh.hpp"

namespace sqgrasp::detail {

/// Signed solid angle of the triangle (a, b, c) seen from the origin (Van Oosterom and Strackee).
inline double solid_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  return 2.0 * std::atan2(a.dot(b.cross(c)), la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
}

class WindingTree {
 public:
  WindingTree() = default;
  explicit WindingTree(const TriangleMesh& mesh);
  /// The winding number at `p`: the summed solid angles of the faces over 4 pi.
  double winding_number(const Eigen::Vector3d& p) const;

 private:
  struct Edge {
    int lo, hi;    // vertex indices, lo < hi
    int multiple;  // net count of the directed edge lo -> hi in the cluster's faces (negative: hi -> lo)
  };
  struct Node {
    Eigen::AlignedBox3d box;  // grown by a margin, so a point outside it is surely outside the faces
    Eigen::Vector3d fan_center;
    int left = -1, right = -1;  // children, or -1 for a leaf
    int begin = 0, end = 0;     // leaf: face range in order_
    int edges_begin = 0, edges_end = 0;
  };
  int build(int begin, int end, const std::vector<Eigen::Vector3d>& centers, std::vector<Edge>& boundary);

  Vertices vertices_;
  Faces faces_;
  std::vector<Node> nodes_;
  std::vector<int> order_;
  std::vector<Edge> edges_;
};

}  // namespace sqgrasp::detail
