#include "sqgrasp/grasp_batch.hpp"

#include <cmath>

namespace sqgrasp {

GraspBatch to_batch(const std::vector<GraspResult>& results, int num_dofs, int num_joints, bool with_contacts) {
  const Eigen::Index n = static_cast<Eigen::Index>(results.size());
  GraspBatch b;
  b.status.resize(n);
  b.quality.resize(n);
  b.volume.resize(n);
  b.num_contacts.resize(n);
  b.link_mask.resize(static_cast<size_t>(n));
  b.dofs.resize(n, num_dofs);
  b.joints.resize(n, num_joints);
  b.breakaway.resize(n, num_joints);
  b.palm_pose.resize(n, 16);
  b.approach_distance.resize(n);
  b.backoff.resize(n);
  b.min_gap.resize(n);
  b.close_iterations.resize(n);
  b.distance_queries.resize(n);
  b.times.resize(n, 5);
  Eigen::Index contacts = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const GraspResult& r = results[i];
    b.status[i] = static_cast<int>(r.status);
    b.quality[i] = r.quality;
    b.volume[i] = r.volume;
    b.num_contacts[i] = static_cast<int>(r.contacts.size());
    b.link_mask[i] = r.link_mask;
    // An invalid request stops before the hand is posed: its DOFs are absent, shown as NaN.
    const bool posed = r.dofs.size() == num_dofs;
    for (int k = 0; k < num_dofs; ++k) b.dofs(i, k) = posed ? r.dofs[k] : std::nan("");
    for (int k = 0; k < num_joints; ++k) {
      b.joints(i, k) = posed ? r.joints[k] : std::nan("");
      b.breakaway(i, k) = posed && r.breakaway[k];
    }
    const Eigen::Matrix4d m = r.palm_pose.matrix();
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) b.palm_pose(i, 4 * a + c) = m(a, c);
    b.approach_distance[i] = r.approach_distance;
    b.backoff[i] = r.backoff;
    b.min_gap[i] = r.min_gap;
    b.close_iterations[i] = r.close_iterations;
    b.distance_queries[i] = r.distance_queries;
    b.times.row(i) << r.times.place, r.times.approach, r.times.close, r.times.contacts, r.times.quality;
    contacts += static_cast<Eigen::Index>(r.contacts.size());
  }
  if (!with_contacts) return b;
  b.contact_grasp.resize(contacts);
  b.contact_position.resize(contacts, 3);
  b.contact_normal.resize(contacts, 3);
  b.contact_mu.resize(contacts);
  b.contact_gap.resize(contacts);
  b.contact_link.resize(contacts);
  Eigen::Index j = 0;
  for (Eigen::Index i = 0; i < n; ++i)
    for (const Contact& c : results[i].contacts) {
      b.contact_grasp[j] = static_cast<int>(i);
      b.contact_position.row(j) = c.position.transpose();
      b.contact_normal.row(j) = c.normal.transpose();
      b.contact_mu[j] = c.mu;
      b.contact_gap[j] = c.gap;
      b.contact_link[j] = c.link;
      ++j;
    }
  return b;
}

GraspBatch test_batch(const GraspTester& tester, const std::vector<GraspRequest>& requests, int threads,
                      bool with_contacts) {
  return to_batch(tester.test_many(requests, threads), tester.hand().num_dofs(), tester.hand().num_joints(),
                  with_contacts);
}

}  // namespace sqgrasp
