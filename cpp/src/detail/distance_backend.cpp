#include "detail/distance_backend.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <utility>

#include "detail/fcl_geometry.hpp"
#include "detail/tester_model.hpp"

namespace sqgrasp::detail {

// ---- ExactPartsBackend ----------------------------------------------------------------------------

void ExactPartsBackend::prepare(const TesterModel& m, Workspace& ws) const {
  ExactPartsScratch& s = ws.parts;
  const size_t nb = m.links.size();
  s.posed_version.assign(nb, -1);
  s.posed_pose.resize(nb);
  s.pose_generation.assign(nb, 0);
  s.object_hit.resize(nb);
  s.object_hit_generation.assign(nb, -1);
  s.posed.resize(nb);
  s.warm.resize(nb);
  s.part_order.resize(nb);
  for (size_t b = 0; b < nb; ++b) {
    const size_t np = m.links[b].parts.size();
    s.posed[b].resize(np);
    s.warm[b].assign(np, {});
    s.part_order[b].resize(np);
    for (size_t p = 0; p < np; ++p) s.part_order[b][p] = static_cast<int>(p);
  }
  s.pair_warm.resize(m.self_pairs.size());
  for (size_t k = 0; k < m.self_pairs.size(); ++k) {
    const auto [a, b] = m.self_pairs[k];
    s.pair_warm[k].assign(m.links[a].parts.size() * m.links[b].parts.size(), ExactPartsScratch::PairWarm{});
  }
}

const std::vector<PosedPart>& ExactPartsBackend::posed_parts(const TesterModel& m, Workspace& ws, int b) const {
  ExactPartsScratch& s = ws.parts;
  if (s.posed_version[b] != ws.version) {
    // A link whose chain did not move (the palm while closing, a stopped finger) gets a pose that
    // is bit for bit the one before, and so would its posed parts: only a changed pose is reposed.
    if (s.posed_version[b] < 0 || std::memcmp(s.posed_pose[b].data(), ws.poses[b].data(), sizeof(double) * 16) != 0) {
      const auto& parts = m.links[b].parts;
      for (size_t p = 0; p < parts.size(); ++p) s.posed[b][p].set(parts[p], ws.poses[b]);
      s.posed_pose[b] = ws.poses[b];
      ++s.pose_generation[b];
    }
    s.posed_version[b] = ws.version;
  }
  return s.posed[b];
}

// Link b against the object: the smallest distance over its parts, 0 when one overlaps.
MeshHit ExactPartsBackend::nearest(const TesterModel& m, Workspace& ws, int b) const {
  const auto& pp = posed_parts(m, ws, b);
  ExactPartsScratch& s = ws.parts;
  if (s.object_hit_generation[b] == s.pose_generation[b]) return s.object_hit[b];
  const auto& tree = m.object.collision().distance_tree;
  MeshHit hit;
  auto& order = s.part_order[b];
  int closest = -1;
  for (size_t k = 0; k < order.size(); ++k) {
    const int p = order[k];
    if (tree.nearest(pp[p], s.warm[b][p], hit)) closest = static_cast<int>(k);
    if (hit.overlap) break;
  }
  if (closest > 0) std::rotate(order.begin(), order.begin() + closest, order.begin() + closest + 1);
  s.object_hit[b] = hit;
  s.object_hit_generation[b] = s.pose_generation[b];
  return hit;
}

double ExactPartsBackend::object_gap(const TesterModel& m, Workspace& ws, int b, Eigen::Vector3d& on_hand,
                                     Eigen::Vector3d& on_object) const {
  ++ws.queries;
  const MeshHit hit = nearest(m, ws, b);
  on_hand = hit.on_part;
  on_object = hit.on_mesh;
  return hit.overlap ? 0.0 : hit.distance;
}

double ExactPartsBackend::pair_gap(const TesterModel& m, Workspace& ws, int k) const {
  ++ws.queries;
  const auto [a, b] = m.self_pairs[k];
  const auto& pa = posed_parts(m, ws, a);
  const auto& pb = posed_parts(m, ws, b);
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < pa.size(); ++i)
    for (size_t j = 0; j < pb.size(); ++j) {
      if ((pa[i].center - pb[j].center).norm() - pa[i].radius - pb[j].radius >= best) continue;
      auto& w = ws.parts.pair_warm[k][i * pb.size() + j];
      const GjkResult r = gjk_distance(pa[i].points(), pb[j].points(), w.simplex, w.ia, w.ib, best);
      if (r.cut) continue;
      w = {r.ia, r.ib, r.simplex};
      if (r.overlap) return 0.0;
      best = std::min(best, r.distance);
    }
  return best;
}

MeshHit ExactPartsBackend::contact_hit(const TesterModel& m, Workspace& ws, int b) const {
  ++ws.queries;
  MeshHit hit = nearest(m, ws, b);
  if (hit.overlap) hit.distance = 0.0;
  return hit;
}

void ExactPartsBackend::contact_candidates(const TesterModel& m, Workspace& ws, int b, const MeshHit& hit,
                                           double threshold, ContactCandidates& out) const {
  out.clear();
  out.skip_apart = true;
  const auto& pp = posed_parts(m, ws, b);
  const auto& tree = m.object.collision().distance_tree;
  std::vector<std::pair<int, int>> face_parts;
  for (size_t p = 0; p < pp.size(); ++p) {
    const size_t first = out.faces.size();
    tree.within(pp[p], threshold + kSkipMargin, out.faces, &hit);
    for (size_t i = first; i < out.faces.size(); ++i) face_parts.emplace_back(out.faces[i], static_cast<int>(p));
  }
  std::sort(face_parts.begin(), face_parts.end());
  out.faces.clear();
  for (const auto& [f, p] : face_parts) {
    if (out.faces.empty() || out.faces.back() != f) {
      out.faces.push_back(f);
      out.part_mask.push_back(0);
    }
    out.part_mask.back() |= std::uint64_t{1} << p;
  }
}

// ---- FclReferenceBackend --------------------------------------------------------------------------

double FclReferenceBackend::object_gap(const TesterModel& m, Workspace& ws, int b, Eigen::Vector3d& on_hand,
                                       Eigen::Vector3d& on_object) const {
  ++ws.queries;
  const auto r = distance(*m.links[b].bvh, ws.poses[b], *m.object.collision().bvh, Eigen::Isometry3d::Identity());
  on_hand = r.point_a;
  on_object = r.point_b;
  return r.distance;
}

double FclReferenceBackend::pair_gap(const TesterModel& m, Workspace& ws, int k) const {
  ++ws.queries;
  const auto [a, b] = m.self_pairs[k];
  return distance(*m.links[a].bvh, ws.poses[a], *m.links[b].bvh, ws.poses[b]).distance;
}

MeshHit FclReferenceBackend::contact_hit(const TesterModel& m, Workspace& ws, int b) const {
  MeshHit hit;
  hit.distance = object_gap(m, ws, b, hit.on_part, hit.on_mesh);
  return hit;
}

void FclReferenceBackend::contact_candidates(const TesterModel& m, Workspace& ws, int b, const MeshHit&,
                                             double threshold, ContactCandidates& out) const {
  out.clear();
  const LinkGeometry& g = m.links[b];
  Eigen::AlignedBox3d query;
  for (Eigen::Index i = 0; i < g.vertices.rows(); ++i)
    query.extend(ws.poses[b] * Eigen::Vector3d(g.vertices.row(i).transpose()));
  query.min().array() -= threshold;
  query.max().array() += threshold;
  m.object.collision().tree.query(query, out.faces);
  std::sort(out.faces.begin(), out.faces.end());
}

}  // namespace sqgrasp::detail
