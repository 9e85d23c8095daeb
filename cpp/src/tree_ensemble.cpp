#include "sqgrasp/tree_ensemble.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace sqgrasp {

TreeEnsemble::TreeEnsemble(std::vector<std::int32_t> feature, std::vector<double> threshold,
                           std::vector<std::int32_t> left, std::vector<std::int32_t> right, std::vector<double> value,
                           std::vector<std::int32_t> roots, double baseline, int n_features)
    : feature_(std::move(feature)),
      left_(std::move(left)),
      right_(std::move(right)),
      roots_(std::move(roots)),
      threshold_(std::move(threshold)),
      value_(std::move(value)),
      baseline_(baseline),
      n_features_(n_features) {
  const std::size_t n = feature_.size();
  if (threshold_.size() != n || left_.size() != n || right_.size() != n || value_.size() != n)
    throw std::invalid_argument("TreeEnsemble: feature, threshold, left, right and value must have one entry per node");
  if (n_features_ < 1) throw std::invalid_argument("TreeEnsemble: n_features must be >= 1");
  if (!std::isfinite(baseline_)) throw std::invalid_argument("TreeEnsemble: baseline must be finite");
  for (std::size_t t = 0; t < roots_.size(); ++t) {
    // a tree owns the nodes from its root to the next tree's root: every child lies after its parent
    // and inside that range, so a walk visits strictly increasing nodes and ends at a leaf
    const std::int64_t lo = roots_[t];
    const std::int64_t hi = t + 1 < roots_.size() ? roots_[t + 1] : static_cast<std::int64_t>(n);
    if (lo < 0 || lo >= hi || hi > static_cast<std::int64_t>(n))
      throw std::invalid_argument("TreeEnsemble: roots must be increasing node indices, tree " + std::to_string(t) +
                                  " starts at " + std::to_string(lo));
    for (std::int64_t i = lo; i < hi; ++i) {
      if (feature_[i] < 0) {
        if (!std::isfinite(value_[i]))
          throw std::invalid_argument("TreeEnsemble: leaf " + std::to_string(i) + " has a non-finite value");
        continue;
      }
      if (feature_[i] >= n_features_)
        throw std::invalid_argument("TreeEnsemble: node " + std::to_string(i) + " splits on feature " +
                                    std::to_string(feature_[i]) + ", allowed < " + std::to_string(n_features_));
      for (std::int64_t c : {static_cast<std::int64_t>(left_[i]), static_cast<std::int64_t>(right_[i])})
        if (c <= i || c >= hi)
          throw std::invalid_argument("TreeEnsemble: node " + std::to_string(i) + " has child " + std::to_string(c) +
                                      ", allowed a node after it in tree " + std::to_string(t));
    }
  }
}

Eigen::VectorXd TreeEnsemble::predict(const Eigen::Ref<const RowMatrix>& X) const {
  if (X.cols() != n_features_)
    throw std::invalid_argument("TreeEnsemble::predict: X has " + std::to_string(X.cols()) + " columns, allowed " +
                                std::to_string(n_features_));
  Eigen::VectorXd out = Eigen::VectorXd::Constant(X.rows(), baseline_);
  for (Eigen::Index r = 0; r < X.rows(); ++r) {
    const double* row = X.data() + r * X.outerStride();
    double sum = 0.0;
    for (const std::int32_t root : roots_) {
      std::int32_t i = root;
      while (feature_[i] >= 0) {
        const double x = row[feature_[i]];
        i = (x <= threshold_[i]) ? left_[i] : right_[i];  // NaN compares false: right
      }
      sum += value_[i];
    }
    out[r] += sum;
  }
  return out;
}

}  // namespace sqgrasp
