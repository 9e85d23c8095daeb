#include "sqgrasp/quality.hpp"

#include "detail/contact_patch.hpp"
#include "quality_detail.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace sqgrasp {

double force_closure_tolerance(double scale) { return 1e-9 * scale; }

QualityResult wrench_space_quality(const Wrenches& wrenches, const QualityOptions& options) {
  switch (options.method) {
    case QualityMethod::Hull: {
      QualityResult r = hull_quality(wrenches);
      if (!options.compute_volume) r.volume = 0.0;
      return r;
    }
    case QualityMethod::Fast:
      return fast_quality(wrenches, options.compute_volume);
  }
  throw std::invalid_argument("options.method = " + std::to_string(static_cast<int>(options.method)) +
                              " is out of range: allowed QualityMethod::Fast (0) or QualityMethod::Hull (1)");
}

QualityResult grasp_quality(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                            const QualityOptions& options) {
  const Wrenches w = contact_wrenches(contacts, center, torque_scale, options.cone_edges);
  // The reference method and epsilon alone are exact and bounded as they are.
  if (options.method != QualityMethod::Fast || !options.compute_volume) return wrench_space_quality(w, options);
  const int n = static_cast<int>(contacts.size());
  const int fallback = options.volume_exact_fallback_wrenches;
  if (options.volume_max_contacts <= 0 || n <= options.volume_max_contacts) {
    QualityResult r = detail::fast_quality_bounded(w, true, fallback);
    r.volume_contacts = n;
    return r;
  }
  // Too many contacts for the whole hull (flat patches): epsilon exact on all of them, the volume on
  // the thinned set. The epsilon run is the one a volume run would make first, so epsilon is the same
  // number either way.
  QualityResult r = detail::fast_quality_bounded(w, false, fallback);
  const std::vector<int> keep = detail::thin_patches(contacts, options.volume_max_contacts);
  Contacts kept;
  kept.reserve(keep.size());
  for (int i : keep) kept.push_back(contacts[i]);
  const QualityResult v =
      detail::fast_quality_bounded(contact_wrenches(kept, center, torque_scale, options.cone_edges), true, fallback);
  r.volume = v.volume;
  r.volume_contacts = static_cast<int>(kept.size());
  r.volume_joggle = v.volume_joggle;
  r.retries += v.retries;
  if (v.method == QualityMethod::Hull) r.method = QualityMethod::Hull;
  return r;
}

}  // namespace sqgrasp
