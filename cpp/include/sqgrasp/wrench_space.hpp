/// \file wrench_space.hpp
/// \brief The contact wrenches that span a grasp's wrench space: GraspIt!'s friction pyramids
/// (graspit-facts.md §4.2-4.3) in its tangent frame, torques about a centre scaled by 1/R.
#pragma once

#include "sqgrasp/contact.hpp"

#include <Eigen/Core>

namespace sqgrasp {

/// One wrench [fx, fy, fz, tx, ty, tz] per row. Row-major so that a row is one contiguous wrench,
/// which is what numpy (N, 6) arrays and the hull codes want.
using Wrench = Eigen::Matrix<double, 6, 1>;
using Wrenches = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;

/// \brief GraspIt!'s contact tangent frame (Contact::Contact): t1 = n x X normalised, or n x Z when
/// |n . X| > 1 - 1e-9; t2 = n x t1. Tied to the object's X axis on purpose: the pyramids' edges, and
/// so epsilon, are only invariant under rotations about X, exactly as in GraspIt!.
/// \param n unit normal (not checked here).
void tangent_frame(const Eigen::Vector3d& n, Eigen::Vector3d& t1, Eigen::Vector3d& t2);

/// \brief All contact wrenches of a grasp, `cone_edges` per contact with friction and one per
/// frictionless (mu = 0) contact, contact by contact in order.
///
/// Edge j of a contact's pyramid has unit normal height: f = n + mu (cos(2 pi j/k) t1 + sin(2 pi j/k) t2),
/// and its wrench is [f, (p - c) x f / R] with p the contact position, c `center` and R `torque_scale`.
/// Normals point into the object (the push direction); any finite, non-zero normal is normalised
/// first (only its direction means anything).
/// \throws std::invalid_argument naming the argument on a non-finite position or normal, a normal
/// shorter than 1e-12, mu < 0 or not finite, center not finite, torque_scale <= 0 or not finite,
/// cone_edges < 3 or > 1024.
Wrenches contact_wrenches(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                          int cone_edges = 8);

/// \brief Number of rows contact_wrenches returns (cone_edges per contact with mu > 0, 1 per mu = 0).
Eigen::Index num_contact_wrenches(const Contacts& contacts, int cone_edges = 8);

}  // namespace sqgrasp
