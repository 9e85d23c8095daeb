#include "sqgrasp/quality.hpp"

#include <stdexcept>
#include <string>

namespace sqgrasp {

double force_closure_tolerance(double scale) { return 1e-9 * scale; }

QualityResult wrench_space_quality(const Wrenches& wrenches, const QualityOptions& options) {
  switch (options.method) {
    case QualityMethod::Hull: {
      QualityResult r = hull_quality(wrenches);
      if (!options.compute_volume) r.volume = 0.0;
      return r;
    }
  }
  throw std::invalid_argument("options.method = " + std::to_string(static_cast<int>(options.method)) +
                              " is out of range: allowed QualityMethod::Hull (1)");
}

QualityResult grasp_quality(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                            const QualityOptions& options) {
  return wrench_space_quality(contact_wrenches(contacts, center, torque_scale, options.cone_edges), options);
}

}  // namespace sqgrasp
