/// \file grasp_batch.hpp
/// \brief Many grasps' results as a struct of arrays: one row per grasp, contacts flat over the batch.
/// This is what the Python binding (and any other language's) wraps as arrays without a loop of its own.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "sqgrasp/grasp_tester.hpp"

namespace sqgrasp {

struct GraspBatch {
  using Rows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  Eigen::VectorXi status;                ///< GraspStatus codes
  Eigen::VectorXd quality, volume;       ///< epsilon, wrench-space volume
  Eigen::VectorXi num_contacts;          ///< contacts of each grasp
  std::vector<std::uint64_t> link_mask;  ///< bit b: hand link b touches
  Rows dofs;                             ///< N x DOFs, rad or mm (DofModel::unit; NaN for an invalid request)
  Rows joints;                           ///< N x joints, rad or mm (prismatic; NaN for an invalid request)
  Eigen::Matrix<bool, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> breakaway;  ///< N x joints
  Rows palm_pose;  ///< N x 16: the final palm pose, row-major 4x4 (object frame, mm)
  Eigen::VectorXd approach_distance, backoff, min_gap;  ///< mm
  Eigen::VectorXi close_iterations, distance_queries;
  Rows times;  ///< N x 5 seconds: place, approach, close, contacts, quality
  // Contacts, flat over the batch; empty unless asked for.
  Eigen::VectorXi contact_grasp;          ///< the row each contact belongs to
  Rows contact_position, contact_normal;  ///< M x 3: on the object, mm; into the object
  Eigen::VectorXd contact_mu, contact_gap;
  Eigen::VectorXi contact_link;
};

/// Lays `results` out as arrays; `with_contacts` also flattens their contacts.
GraspBatch to_batch(const std::vector<GraspResult>& results, int num_dofs, int num_joints, bool with_contacts);

/// `tester.test_many(requests, threads)` as arrays.
GraspBatch test_batch(const GraspTester& tester, const std::vector<GraspRequest>& requests, int threads = 0,
                      bool with_contacts = false);

}  // namespace sqgrasp
