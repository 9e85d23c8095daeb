// Closest points between triangle features (Ericson, Real-Time Collision Detection, 5.1.5 and
// 5.1.9, re-derived): the primitives GraspIt!'s 15-test triangle-triangle contact finder needs.
#pragma once

#include <Eigen/Core>

namespace sqgrasp::detail {

/// Closest point of triangle (a, b, c) to p.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                          const Eigen::Vector3d& c);

/// Closest points c1 on segment p1q1 and c2 on p2q2; returns their squared distance.
double closest_points_segments(const Eigen::Vector3d& p1, const Eigen::Vector3d& q1, const Eigen::Vector3d& p2,
                               const Eigen::Vector3d& q2, Eigen::Vector3d& c1, Eigen::Vector3d& c2);

}  // namespace sqgrasp::detail
