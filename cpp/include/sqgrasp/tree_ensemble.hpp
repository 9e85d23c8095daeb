/// \file tree_ensemble.hpp
/// \brief A sum of binary regression trees (a gradient-boosted model's prediction) evaluated on rows of
/// features. Why in C++: the geometry prior ranks thousands of candidate grasps each plan call, and a
/// tree walk is branchy, scalar work that numpy can only do one level of every tree at a time.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace sqgrasp {

/// \brief Trees stored as flat node arrays (all trees' nodes back to back). A node is a split when
/// `feature[i] >= 0`: a row goes to `left[i]` when its feature value is <= `threshold[i]` (and is not
/// NaN), to `right[i]` otherwise; a leaf (`feature[i] < 0`) adds `value[i]`. The prediction is
/// `baseline` plus one leaf value per tree, each tree entered at its node `roots[t]`.
class TreeEnsemble {
 public:
  using RowMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  /// \throws std::invalid_argument when the arrays differ in length, a root or child is out of range,
  /// a child does not come after its parent within the tree (so every walk ends), or a split's feature
  /// is >= n_features.
  TreeEnsemble(std::vector<std::int32_t> feature, std::vector<double> threshold, std::vector<std::int32_t> left,
               std::vector<std::int32_t> right, std::vector<double> value, std::vector<std::int32_t> roots,
               double baseline, int n_features);

  /// One prediction per row of `X` (rows x n_features).
  /// \throws std::invalid_argument when X has another number of columns.
  Eigen::VectorXd predict(const Eigen::Ref<const RowMatrix>& X) const;

  int n_features() const { return n_features_; }
  int n_trees() const { return static_cast<int>(roots_.size()); }
  int n_nodes() const { return static_cast<int>(feature_.size()); }

 private:
  std::vector<std::int32_t> feature_, left_, right_, roots_;
  std::vector<double> threshold_, value_;
  double baseline_;
  int n_features_;
};

}  // namespace sqgrasp
