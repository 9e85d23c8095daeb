/// \file fit.hpp
/// \brief Superquadric recovery: one superquadric (pose, semi-axes, e1, e2) fitted to a point cloud.
///
/// The method follows the published description of EMS (Liu et al., CVPR 2022): the points are a mixture
/// of a Gaussian about the surface (inliers, radial distance) and a uniform density over the cloud's
/// bounding box (outliers); EM alternates the posterior inlier probabilities (E-step) with a weighted
/// least-squares fit of the 11 parameters (M-step, here a bounded Levenberg-Marquardt with an analytic
/// Jacobian); after convergence, "switching" tries equivalent or near-equivalent parameterisations (the
/// e1 axis moved to another principal axis with e1 and e2 exchanged, a 45-degree turn about the e1 axis
/// with e2 -> 2 - e2) and keeps one when its likelihood is higher, to leave local optima. Where two
/// principal spreads are nearly equal (a square cross-section), the start turned 45 degrees between those
/// axes is tried as well, since the principal axes do not fix that turn. Optionally (FitOptions::taper,
/// ::bend) Solina & Bajcsy's tapering and bending are fitted too, after the undeformed search.
#pragma once

#include "sqgrasp/superquadric.hpp"

#include <Eigen/Core>

#include <cstdint>

namespace sqgrasp {

/// \brief Options of `fit`. The defaults are EMS's published defaults where it has them.
struct FitOptions {
  /// Prior probability that a point is an outlier (the uniform component's weight), 0 <= w0 < 1.
  double outlier_ratio = 0.1;
  /// EM iterations at most (each: one E-step, one M-step of at most `max_lm_iterations`).
  int max_em_iterations = 20;
  /// EM stops when the relative change of the weighted cost falls below this.
  double em_tolerance = 1e-3;
  /// Rounds of switching to equivalent parameterisations (0: none).
  int max_switches = 2;
  /// Levenberg-Marquardt steps per M-step at most.
  int max_lm_iterations = 10;
  /// Lower bound of e1 and e2 (upper bound 2: convex superquadrics). Below ~0.1 the powers 2/e reach
  /// 20 and more and the residual's curvature is too stiff for a stable fit at any sampling density.
  double min_exponent = 0.1;
  /// The search (EM from the principal axes and every switching candidate) runs on at most this many
  /// points; the best solution is then refined by EM on all points (0: search on all points). The subset
  /// is a pseudo-random function of each point's position in the normalised frame that is symmetric under
  /// the frame's axis signs and order, so it does not depend on the input's frame, scale or order.
  int max_search_points = 500;
  /// Picks that subset (different seeds, different subsets); unused when every point is searched.
  std::uint64_t seed = 0;
  /// Also fit Solina & Bajcsy's tapering (kx, ky) and/or bending (k, alpha) of the e1 axis (see
  /// `Deformation`). The undeformed search runs first; the deformed model then starts from its solution
  /// with the e1 axis on each of the solution's three axes, and is refined on all points. Its residual is
  /// the distance along the deformed superquadric's radius, with a forward-difference Jacobian (each LM
  /// step costs 1 + 15 evaluations instead of 1). Both false: the undeformed fit, exactly as without them.
  bool taper = false;
  bool bend = false;
};

/// \brief What `fit` returns.
struct FitResult {
  /// The fitted superquadric: semi-axes in the input's units and its pose (own frame -> input frame); with
  /// `taper` or `bend`, its deformation (curvature in the input's inverse units).
  Superquadric shape;
  /// Posterior inlier probability of each input point, in input order.
  Eigen::VectorXd inlier_probability;
  /// RMS radial distance (input units) from the points with inlier probability > 0.5 to the surface.
  double residual = 0.0;
  /// Levenberg-Marquardt steps taken in all (every EM iteration and every switching candidate).
  int iterations = 0;
  /// EM iterations of the kept solution.
  int em_iterations = 0;
  /// Switching candidates that improved the fit and were kept.
  int switches = 0;
  /// Standard deviation of the inlier Gaussian at the end (input units).
  double sigma = 0.0;
};

/// \brief Fits one superquadric to `points` (3 x N, any units and frame); deterministic for a seed.
///
/// The fit runs in normalised units (centroid at the origin, principal axes as the frame, unit RMS
/// radius), so it is invariant to a rigid transform and a uniform scaling of the cloud, and to the points'
/// order up to rounding. \throws std::invalid_argument on fewer than 10 points, a non-finite coordinate,
/// all points equal, points on a line or a plane, or options out of range; the message names the problem.
FitResult fit(const Eigen::Matrix3Xd& points, const FitOptions& options = FitOptions());

}  // namespace sqgrasp
