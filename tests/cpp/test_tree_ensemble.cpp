// TreeEnsemble against hand-worked trees and an independent recursive walk of random trees; and the
// structures it must refuse (a walk that could loop, a split on a missing feature).
#include <gtest/gtest.h>

#include "sqgrasp/tree_ensemble.hpp"

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

using namespace sqgrasp;
using Rows = TreeEnsemble::RowMatrix;

namespace {
// Two trees over 2 features: t0 splits x0 <= 1 into leaves 10 / (x1 <= 0 ? 20 : 30); t1 is one leaf, -1.
TreeEnsemble two_trees() {
  //                 0   1   2   3   4   5
  std::vector<std::int32_t> f = {0, -1, 1, -1, -1, -1};
  std::vector<double> thr = {1.0, 0, 0.0, 0, 0, 0};
  std::vector<std::int32_t> l = {1, 0, 3, 0, 0, 0}, r = {2, 0, 4, 0, 0, 0};
  std::vector<double> v = {0, 10, 0, 20, 30, -1};
  return TreeEnsemble(f, thr, l, r, v, {0, 5}, 0.5, 2);
}
}  // namespace

TEST(TreeEnsemble, HandWorkedTrees) {
  const TreeEnsemble t = two_trees();
  Rows X(5, 2);
  X << 0.0, 5.0,                                      // x0 <= 1: 10
      1.0, 5.0,                                       // x0 == threshold goes left: 10
      2.0, -1.0,                                      // right, x1 <= 0: 20
      2.0, 0.5,                                       // right, x1 > 0: 30
      std::numeric_limits<double>::quiet_NaN(), 0.0;  // NaN goes right, then x1 <= 0: 20
  const Eigen::VectorXd p = t.predict(X);
  const double want[] = {10, 10, 20, 30, 20};
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(p[i], 0.5 + want[i] - 1.0) << "row " << i;
  EXPECT_EQ(t.n_trees(), 2);
  EXPECT_EQ(t.n_nodes(), 6);
}

TEST(TreeEnsemble, RandomTreesMatchARecursiveWalk) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n_features = 4;
  std::vector<std::int32_t> f, l, r, roots;
  std::vector<double> thr, v;
  // grow each tree breadth-first: a node splits with probability 0.6 until depth 5
  struct Pending {
    int node, depth;
  };
  for (int t = 0; t < 7; ++t) {
    roots.push_back(static_cast<int>(f.size()));
    std::vector<Pending> queue = {{static_cast<int>(f.size()), 0}};
    f.push_back(-1);
    l.push_back(0);
    r.push_back(0);
    thr.push_back(0);
    v.push_back(u(rng));
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const Pending p = queue[q];
      if (p.depth >= 5 || u(rng) < -0.2) continue;
      f[p.node] = static_cast<int>(rng() % n_features);
      thr[p.node] = u(rng);
      for (int side = 0; side < 2; ++side) {
        const int c = static_cast<int>(f.size());
        (side ? r : l)[p.node] = c;
        f.push_back(-1);
        l.push_back(0);
        r.push_back(0);
        thr.push_back(0);
        v.push_back(u(rng));
        queue.push_back({c, p.depth + 1});
      }
    }
  }
  const TreeEnsemble t(f, thr, l, r, v, roots, 0.25, n_features);
  std::function<double(int, const double*)> walk = [&](int i, const double* x) -> double {
    if (f[i] < 0) return v[i];
    return walk(x[f[i]] <= thr[i] ? l[i] : r[i], x);
  };
  Rows X(200, n_features);
  for (int i = 0; i < X.rows(); ++i)
    for (int j = 0; j < n_features; ++j) X(i, j) = u(rng);
  const Eigen::VectorXd p = t.predict(X);
  for (int i = 0; i < X.rows(); ++i) {
    double want = 0.25;
    for (int root : roots) want += walk(root, X.row(i).data());
    EXPECT_NEAR(p[i], want, 1e-12) << "row " << i;
  }
}

TEST(TreeEnsemble, RefusesStructuresAWalkCouldNotFinish) {
  // a child before its parent (a loop), a child in the next tree, a split on feature 2 of 2
  EXPECT_THROW(TreeEnsemble({0, -1, -1}, {0, 0, 0}, {0, 0, 0}, {2, 0, 0}, {0, 1, 2}, {0}, 0, 2), std::invalid_argument);
  EXPECT_THROW(TreeEnsemble({0, -1, -1, -1}, {0, 0, 0, 0}, {1, 0, 0, 0}, {3, 0, 0, 0}, {0, 1, 2, 3}, {0, 3}, 0, 2),
               std::invalid_argument);
  EXPECT_THROW(TreeEnsemble({2, -1, -1}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 2}, {0}, 0, 2), std::invalid_argument);
  EXPECT_THROW(TreeEnsemble({-1}, {0}, {0}, {0}, {1}, {1}, 0, 2), std::invalid_argument);  // root past the end
  EXPECT_THROW(TreeEnsemble({-1, -1}, {0}, {0, 0}, {0, 0}, {1, 2}, {0}, 0, 2), std::invalid_argument);  // lengths
  EXPECT_THROW(TreeEnsemble({-1}, {0}, {0}, {0}, {std::nan("")}, {0}, 0, 2), std::invalid_argument);
  const TreeEnsemble ok = two_trees();
  EXPECT_THROW(ok.predict(Rows::Zero(3, 3)), std::invalid_argument);
}
