// Exact distance between a convex polytope (a part of a hand link) and a closed triangle mesh (the
// object): branch and bound over a box tree of the mesh's triangles, with GJK (detail/gjk.hpp) between
// the polytope and one triangle at the leaves. Node lower bounds: the distance between the node's box
// and the polytope's box, and the gap between their projections on the current best separating
// direction. The tree is immutable after construction; all query state lives in the caller's objects.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <limits>
#include <vector>

#include "detail/gjk.hpp"
#include "sqgrasp/mesh.hpp"

namespace sqgrasp::detail {

/// A convex polytope in its own (link) frame: its vertices and where its faces sit in the link's mesh.
struct ConvexPart {
  std::vector<double> x, y, z;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< bounding sphere
  double radius = 0.0;
  Eigen::Vector3d box_center = Eigen::Vector3d::Zero(), box_half = Eigen::Vector3d::Zero();  ///< own-frame box
  explicit ConvexPart(const TriangleMesh& mesh);
  ConvexPart() = default;
  int size() const { return static_cast<int>(x.size()); }
};

/// A part at a pose: world vertices, their box, the bounding sphere's centre and the part's own box
/// (an oriented box in the world: centre, axes as the columns of `axes`, half sizes).
struct PosedPart {
  std::vector<double> x, y, z;
  Eigen::Vector3d lo, hi, center;
  double radius = 0.0;
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d obb_center = Eigen::Vector3d::Zero(), obb_half = Eigen::Vector3d::Zero();
  /// The own box's extent along each of its axes (centre projection -/+ half size), for the triangle bounds.
  double obb_lo[3] = {0, 0, 0}, obb_hi[3] = {0, 0, 0};
  void set(const ConvexPart& part, const Eigen::Isometry3d& pose);
  PointSet points() const { return {x.data(), y.data(), z.data(), static_cast<int>(x.size())}; }
};

/// Query statistics (for benchmarks and tests).
struct DistanceStats {
  long nodes = 0, triangles = 0, gjk_calls = 0, gjk_iterations = 0;
};

/// Where the last query of this part ended, to start the next one there.
struct PartWarmStart {
  int triangle = -1;    ///< position in the tree's triangle order (-1: none yet)
  int part_vertex = 0;  ///< a vertex of the part in the last closest simplex
  GjkSimplex
      simplex;  ///< that GJK simplex (part vertex, triangle vertex pairs): where the next run on `triangle` starts
  /// Unit directions (from the triangle toward the part) that GJK ended on for triangles of earlier
  /// queries, direct-mapped by position in the triangle order. The gap between the triangle's and the
  /// part's projections on any unit direction is a lower bound of their distance, so an entry only
  /// saves work: a stale or overwritten one costs a failed test, never a different answer.
  struct Axis {
    int triangle = -1;
    double x = 0, y = 0, z = 0;
    GjkSimplex simplex;  ///< where that GJK run stopped: the next run on the triangle starts there
  };
  static constexpr int kAxes = 32;
  Axis axes[kAxes];
};

/// The closest pair found so far (world frame).
struct MeshHit {
  double distance = std::numeric_limits<double>::infinity();
  Eigen::Vector3d on_part = Eigen::Vector3d::Zero(), on_mesh = Eigen::Vector3d::Zero();
  int face = -1;  ///< mesh face index
  bool overlap = false;
};

class TriangleBvh {
 public:
  TriangleBvh() = default;
  /// leaf_size 16: on the paper's grasps the close stage ran ~4 % faster than with 8 (fewer nodes to
  /// bound; the triangle tests in a leaf are cheap), with 4 ~5 % slower and 24-32 no better.
  explicit TriangleBvh(const TriangleMesh& mesh, int leaf_size = 16);

  /// Lowers `hit` to the distance between the posed part and the mesh if that is smaller than
  /// hit.distance (true when it did). Exact: the true minimum over the mesh's triangles of the
  /// convex-polytope-to-triangle distance (0 with overlap set when the part's solid meets a triangle).
  bool nearest(const PosedPart& part, PartWarmStart& warm, MeshHit& hit, DistanceStats* stats = nullptr) const;

  /// Appends to `faces` every mesh face closer than `reach` to the posed part (the part's solid), each
  /// once, in no particular order. `hint` (optional) is a pair near the part's closest one, its
  /// separating direction tightens the node bounds.
  void within(const PosedPart& part, double reach, std::vector<int>& faces, const MeshHit* hint = nullptr) const;

  int num_triangles() const { return static_cast<int>(tris_.size()); }
  size_t memory_bytes() const;

 private:
  struct Node {
    double c[3], h[3];  // box centre and half sizes
    int first = 0;      // leaf: first triangle; inner: left child (the right one follows it)
    int count = 0;      // leaf: number of triangles; inner: 0
  };
  struct Tri {
    double x[3], y[3], z[3];
    double n[3];  // unit normal (0 if degenerate)
    int face;
  };
  static bool triangle_beyond(const Tri& t, const PosedPart& part, double bound);
  double axis_slack(const PosedPart& part) const;
  void build(int begin, int end, std::vector<int>& order, const std::vector<Eigen::Vector3d>& centers,
             const std::vector<Tri>& tris, int leaf_size);
  std::vector<Node> nodes_;
  std::vector<Tri> tris_;  // in leaf order
};

}  // namespace sqgrasp::detail
