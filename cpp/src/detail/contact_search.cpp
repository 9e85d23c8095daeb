#include "detail/contact_search.hpp"

#include <algorithm>
#include <cstdint>

#include "detail/proximity.hpp"
#include "detail/tester_model.hpp"

namespace sqgrasp::detail {

void find_feature_pairs(const LinkGeometry& g, const Eigen::Isometry3d& pose, const GraspObject& object,
                        const ContactCandidates& candidates, double threshold, std::vector<RawContact>& raw) {
  const double thr = threshold;
  const auto& ov = object.mesh().vertices;
  const auto& of = object.mesh().faces;
  const bool masked = !candidates.part_mask.empty();
  const bool skip = candidates.skip_apart;
  // A face of a mesh that is not a solid has no outside: its normal is turned to face the hand's
  // triangle (they face each other at a contact), the side the hand pushes from.
  const bool two_sided = !object.solid();
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> wv(g.vertices.rows(), 3);
  for (Eigen::Index i = 0; i < wv.rows(); ++i)
    wv.row(i) = (pose * Eigen::Vector3d(g.vertices.row(i).transpose())).transpose();
  std::vector<Eigen::AlignedBox3d> tri_boxes(g.faces.rows());
  for (Eigen::Index t = 0; t < g.faces.rows(); ++t)
    for (int k = 0; k < 3; ++k) tri_boxes[t].extend(Eigen::Vector3d(wv.row(g.faces(t, k)).transpose()));
  for (size_t ci = 0; ci < candidates.faces.size(); ++ci) {
    const int f = candidates.faces[ci];
    const std::uint64_t mask = masked ? candidates.part_mask[ci] : ~std::uint64_t{0};
    const Eigen::Vector3d A = ov.row(of(f, 0)), B = ov.row(of(f, 1)), C = ov.row(of(f, 2));
    const Eigen::Vector3d fn = object.face_normals().row(f);
    Eigen::AlignedBox3d fb;
    fb.extend(A).extend(B).extend(C);
    fb.min().array() -= thr;
    fb.max().array() += thr;
    const Eigen::Vector3d O[3] = {A, B, C};
    const double f_off = fn.dot(A);
    for (Eigen::Index t = 0; t < g.faces.rows(); ++t) {
      if (masked && !((mask >> g.face_part[t]) & 1)) continue;
      if (!tri_boxes[t].intersects(fb)) continue;
      const Eigen::Vector3d H[3] = {wv.row(g.faces(t, 0)).transpose(), wv.row(g.faces(t, 1)).transpose(),
                                    wv.row(g.faces(t, 2)).transpose()};
      if (skip) {
        // `reach` adds a margin far above rounding, so only pairs that are surely apart are skipped.
        const double reach = thr + kSkipMargin;
        const double s0 = fn.dot(H[0]) - f_off, s1 = fn.dot(H[1]) - f_off, s2 = fn.dot(H[2]) - f_off;
        if (std::min({s0, s1, s2}) > reach || std::max({s0, s1, s2}) < -reach) continue;
        const Eigen::Vector3d hn = pose.linear() * Eigen::Vector3d(g.face_normals.row(t).transpose());
        if (hn.squaredNorm() > 0.5) {
          const double h_off = hn.dot(H[0]);
          const double o0 = hn.dot(A) - h_off, o1 = hn.dot(B) - h_off, o2 = hn.dot(C) - h_off;
          if (std::min({o0, o1, o2}) > reach || std::max({o0, o1, o2}) < -reach) continue;
        }
      }
      Eigen::Vector3d facing = fn;
      if (two_sided && (pose.linear() * Eigen::Vector3d(g.face_normals.row(t).transpose())).dot(fn) > 0.0) facing = -fn;
      auto keep = [&](const Eigen::Vector3d& on_obj, const Eigen::Vector3d& on_hand) {
        const double gap = (on_obj - on_hand).norm();
        if (gap < thr) raw.push_back({on_obj, on_hand, gap, facing, f});
      };
      for (int k = 0; k < 3; ++k) keep(closest_point_on_triangle(H[k], A, B, C), H[k]);
      for (int k = 0; k < 3; ++k) keep(O[k], closest_point_on_triangle(O[k], H[0], H[1], H[2]));
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) {
          Eigen::Vector3d c1, c2;
          closest_points_segments(O[i], O[(i + 1) % 3], H[k], H[(k + 1) % 3], c1, c2);
          keep(c1, c2);
        }
    }
  }
}

}  // namespace sqgrasp::detail
