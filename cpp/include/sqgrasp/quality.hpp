/// \file quality.hpp
/// \brief Ferrari-Canny L1 grasp quality: epsilon (distance from the origin to the nearest facet of
/// the convex hull of the contact wrenches) and the hull's volume, as GraspIt! defines them
/// (graspit-facts.md §4.4-4.6), computed exactly on degenerate sets.
///
/// Two methods give the same numbers (to 1e-9, tested on thousands of sets against each other and
/// against qhull):
/// - Hull: CGAL's 6-D triangulation of all wrenches with exact predicates; every facet plane is
///   verified to support the set (floating-point planes of sliver facets are garbage otherwise:
///   dependencies.md "The 6-D hull"). The reference; slow (1-30 ms).
/// - Fast: an expanding-polytope search (EPA) that only builds the facets near the origin
///   (~10-100 us); when the volume is wanted, that polytope grown on into the whole hull by
///   quickhull in double precision. Any numerical anomaly reruns it with a looser tolerance and
///   then falls back to Hull: never a wrong number.
///
/// Every function is thread-safe and keeps no global state (the workspace-less fast_quality reuses
/// a per-thread scratch workspace).
#pragma once

#include "sqgrasp/contact.hpp"
#include "sqgrasp/wrench_space.hpp"

#include <Eigen/Core>

#include <memory>

namespace sqgrasp {

enum class QualityMethod : int {
  Fast = 0,  ///< expanding polytope (epsilon), grown on by quickhull (volume), Hull as fallback
  Hull = 1,  ///< CGAL 6-D triangulation with exact predicates and verified facet planes
};

struct QualityOptions {
  using Method = QualityMethod;
  int cone_edges = 8;          ///< friction pyramid edges per contact (GraspIt!: 8)
  bool compute_volume = true;  ///< the volume needs the whole hull; switch off for epsilon alone
  Method method = Method::Fast;
  /// \name The volume's cost bound (grasp_quality() with Method::Fast only; epsilon is always exact
  /// on every contact, and wrench_space_quality() / fast_quality() / hull_quality() stay exact).
  ///
  /// A flat contact patch gives the corners of its 2-D hull (GraspIt!'s rule): a round one, such as
  /// a polygonal cylinder cap under the palm, gives 20-35 contacts, and the whole 6-D hull of their
  /// wrenches has 10,000-26,000 facets on wrenches so coplanar that the double hull fails and the
  /// exact CGAL hull took 0.1-1.6 s a grasp. Two bounds, neither reached by the paper's grasps
  /// (at most 13 contacts, 6 per link):
  /// @{
  /// More contacts than this: the volume is that of the set thinned by detail::thin_patches (flat
  /// patches lose the corners that shrink them least), a lower bound of the exact volume: within
  /// 0.5 % (median 0.2 %) on the 40 box and cylinder grasps of 13-36 contacts measured, 5-20 ms
  /// instead of 5-40 ms (limit 12: 1.3 %; 24: 0.1 %). QualityResult::volume_contacts says how many
  /// it used. 0: no limit.
  int volume_max_contacts = 16;
  /// When the double hull fails on more wrenches than this, it is retried on the wrenches joggled
  /// by 1e-7 (then 1e-6) of their scale, GraspIt!'s own remedy (qhull `QJ`), instead of the exact
  /// CGAL hull; relative volume error <= 1e-6 (QualityResult::volume_joggle says which). Up to this
  /// many wrenches CGAL decides (tens of ms at 8 contacts). A negative value: always CGAL.
  int volume_exact_fallback_wrenches = 64;
  /// @}
};

struct QualityResult {
  /// Distance from the origin to the nearest hull facet (>= 0), in units of unit-normal-force
  /// wrenches; 0 when the origin is outside the hull or the wrenches do not span 6-D. Values at or
  /// below force_closure_tolerance() mean the origin sits on the boundary within rounding.
  double epsilon = 0.0;
  /// 6-D volume of the hull (0 when it is lower-dimensional or not computed). Fast's double hull
  /// leaves out wrenches within 1e-10 of the scale of a facet, so it may differ from Hull's by that
  /// times the surface area (relative 1e-9 on ordinary grasp sets, more on thin slivers).
  double volume = 0.0;
  /// Outward unit normal of the nearest facet: the disturbance direction the grasp resists least
  /// (it resists epsilon of it). Zero unless force_closure.
  Wrench worst_wrench = Wrench::Zero();
  /// Facets of the polytope the method built: the verified hull facets (Hull, or Fast with the
  /// volume), or the expanding polytope's facets when it stopped (Fast, epsilon only).
  int num_facets = 0;
  /// epsilon > force_closure_tolerance(scale): the origin is strictly inside the hull.
  bool force_closure = false;
  /// Affine dimension of the wrench set (-1 when empty), numerical: wrenches within 1e-10 of the
  /// set's scale of a flat count as on it (rounding makes any 7 wrenches span 6-D exactly). Fast
  /// returns epsilon 0 below 6; Hull takes epsilon from CGAL's exact hull (<= 1e-10 * scale there).
  int rank = -1;
  /// The method that produced these numbers (Hull when Fast fell back for epsilon or the volume).
  QualityMethod method = QualityMethod::Fast;
  /// Times Fast reran with a looser tolerance (0 normally; 2 means it fell back to Hull).
  int retries = 0;
  /// Contacts the volume was computed on (grasp_quality(); 0 elsewhere): all of them, or fewer when
  /// QualityOptions::volume_max_contacts thinned flat patches (the volume is then a lower bound).
  int volume_contacts = 0;
  /// 0 when the volume is exact; else the joggle (relative to the wrench scale) the double hull needed
  /// (QualityOptions::volume_exact_fallback_wrenches).
  double volume_joggle = 0.0;
};

/// \brief The force-closure threshold for a wrench set of the given scale (the largest wrench
/// norm): 1e-9 * scale. Rounding in 6-D hulls leaves epsilons of ~1e-16..1e-11 on sets whose
/// origin lies exactly on the boundary, which must not count as force closure.
double force_closure_tolerance(double scale);

/// \brief Epsilon and volume of the L1 wrench space from CGAL's 6-D hull (the exact reference).
/// Degenerate sets (empty, fewer than 7 affinely independent wrenches, duplicates) give 0 quietly.
/// \throws std::invalid_argument when a wrench is not finite.
QualityResult hull_quality(const Wrenches& wrenches);

/// \brief Reusable scratch memory for fast_quality (one per thread; optional).
class FastQualityWorkspace {
 public:
  FastQualityWorkspace();
  ~FastQualityWorkspace();
  FastQualityWorkspace(FastQualityWorkspace&&) noexcept;
  FastQualityWorkspace& operator=(FastQualityWorkspace&&) noexcept;
  FastQualityWorkspace(const FastQualityWorkspace&) = delete;
  FastQualityWorkspace& operator=(const FastQualityWorkspace&) = delete;

  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

/// \brief Epsilon by the expanding-polytope search; with `compute_volume` the whole hull is built
/// instead (quickhull in double; its nearest facet, verified to support the set, gives epsilon) and
/// gives the volume too. Falls back to hull_quality() when the fast path meets an anomaly twice.
/// Without a workspace argument, a per-thread workspace is reused (its memory stays allocated for
/// the thread's lifetime: fresh memory on every call cost ~40 % more per grasp).
/// \throws std::invalid_argument when a wrench is not finite.
QualityResult fast_quality(const Wrenches& wrenches, bool compute_volume = false);
QualityResult fast_quality(const Wrenches& wrenches, bool compute_volume, FastQualityWorkspace& workspace);

/// \brief hull_quality or fast_quality as `options` ask (cone_edges is ignored here).
QualityResult wrench_space_quality(const Wrenches& wrenches, const QualityOptions& options = {});

/// \brief The grasp tester's entry point: contact wrenches (contact_wrenches) and their quality, the
/// volume's cost bounded as QualityOptions::volume_max_contacts and volume_exact_fallback_wrenches say.
/// \throws std::invalid_argument naming the argument, as contact_wrenches does.
QualityResult grasp_quality(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                            const QualityOptions& options = {});

}  // namespace sqgrasp
