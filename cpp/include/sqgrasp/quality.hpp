/// \file quality.hpp
/// \brief Ferrari-Canny L1 grasp quality: epsilon (distance from the origin to the nearest facet of
/// the convex hull of the contact wrenches) and the hull's volume, as GraspIt! defines them
/// (graspit-facts.md §4.4-4.6), computed exactly on degenerate sets.
///
/// Hull: CGAL's 6-D triangulation of all wrenches with exact predicates; every facet plane is
/// verified to support the set (floating-point planes of sliver facets are garbage otherwise:
/// dependencies.md "The 6-D hull"). Equal to qhull to 1e-9 (tests/python/test_quality.py); 1-30 ms.
///
/// Every function is thread-safe and keeps no global state.
#pragma once

#include "sqgrasp/contact.hpp"
#include "sqgrasp/wrench_space.hpp"

#include <Eigen/Core>

namespace sqgrasp {

enum class QualityMethod : int {
  Hull = 1,  ///< CGAL 6-D triangulation with exact predicates and verified facet planes
};

struct QualityOptions {
  using Method = QualityMethod;
  int cone_edges = 8;          ///< friction pyramid edges per contact (GraspIt!: 8)
  bool compute_volume = true;  ///< the volume needs the whole hull; switch off for epsilon alone
  Method method = Method::Hull;
};

struct QualityResult {
  /// Distance from the origin to the nearest hull facet (>= 0), in units of unit-normal-force
  /// wrenches; 0 when the origin is outside the hull or the wrenches do not span 6-D. Values at or
  /// below force_closure_tolerance() mean the origin sits on the boundary within rounding.
  double epsilon = 0.0;
  /// 6-D volume of the hull (0 when it is lower-dimensional or not computed).
  double volume = 0.0;
  /// Outward unit normal of the nearest facet: the disturbance direction the grasp resists least
  /// (it resists epsilon of it). Zero unless force_closure.
  Wrench worst_wrench = Wrench::Zero();
  /// The verified hull facets (those whose planes support the set).
  int num_facets = 0;
  /// epsilon > force_closure_tolerance(scale): the origin is strictly inside the hull.
  bool force_closure = false;
  /// Affine dimension of the wrench set (-1 when empty), numerical: wrenches within 1e-10 of the
  /// set's scale of a flat count as on it (rounding makes any 7 wrenches span 6-D exactly). Epsilon
  /// still comes from CGAL's exact hull (<= 1e-10 * scale there).
  int rank = -1;
  /// The method that produced these numbers.
  QualityMethod method = QualityMethod::Hull;
};

/// \brief The force-closure threshold for a wrench set of the given scale (the largest wrench
/// norm): 1e-9 * scale. Rounding in 6-D hulls leaves epsilons of ~1e-16..1e-11 on sets whose
/// origin lies exactly on the boundary, which must not count as force closure.
double force_closure_tolerance(double scale);

/// \brief Epsilon and volume of the L1 wrench space from CGAL's 6-D hull (the exact reference).
/// Degenerate sets (empty, fewer than 7 affinely independent wrenches, duplicates) give 0 quietly.
/// \throws std::invalid_argument when a wrench is not finite.
QualityResult hull_quality(const Wrenches& wrenches);

/// \brief The quality of given wrenches as `options` ask (cone_edges is ignored here).
QualityResult wrench_space_quality(const Wrenches& wrenches, const QualityOptions& options = {});

/// \brief The grasp tester's entry point: contact wrenches (contact_wrenches) and their quality.
/// \throws std::invalid_argument naming the argument, as contact_wrenches does.
QualityResult grasp_quality(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                            const QualityOptions& options = {});

}  // namespace sqgrasp
