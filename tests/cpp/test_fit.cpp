// Superquadric recovery (sqgrasp::fit) on clouds sampled from known superquadrics: exact recovery,
// invariance to the cloud's frame, scale and order, outliers, and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include "sqgrasp/fit.hpp"

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d random_pose(std::mt19937& g, double spread) {
  std::normal_distribution<double> n;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::Quaterniond(n(g), n(g), n(g), n(g)).normalized().toRotationMatrix();
  pose.translation() = spread * Eigen::Vector3d(n(g), n(g), n(g));
  return pose;
}

// Exact surface points: eta = asin(u) spreads them over the latitude as a sphere's area does.
Eigen::Matrix3Xd sample(const Superquadric& s, int n, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = s.surface_point(std::asin(u(g)), kPi * u(g));
  return p;
}

// The largest |F(q)^(e1/2) - 1| over points q of `fitted` (relative radial distance to `truth`): zero
// exactly when the two surfaces agree, whatever their parameterisations.
double surface_gap(const Superquadric& truth, const Superquadric& fitted) {
  double gap = 0.0;
  for (int i = 0; i <= 20; ++i) {
    for (int j = 0; j < 40; ++j) {
      const Eigen::Vector3d q = fitted.surface_point(-kPi / 2 + kPi * i / 20, -kPi + 2 * kPi * j / 40);
      gap = std::max(gap, std::abs(std::pow(truth.inside_outside(q), 0.5 * truth.e1()) - 1.0));
    }
  }
  return gap;
}

// Parameters up to the symmetries of a superquadric with e1 != e2: the e1 axis (own z) is fixed up to
// sign, x and y may swap (a 90-degree turn about z).
void expect_same_parameters(const Superquadric& truth, const Superquadric& fitted, double tol) {
  const double size = 2.0 * truth.semi_axes().maxCoeff();
  EXPECT_NEAR(fitted.e1(), truth.e1(), tol);
  EXPECT_NEAR(fitted.e2(), truth.e2(), tol);
  EXPECT_LT((fitted.pose().translation() - truth.pose().translation()).norm(), tol * size);
  const Eigen::Matrix3d rt = truth.pose().linear(), rf = fitted.pose().linear();
  EXPECT_GT(std::abs(rt.col(2).dot(rf.col(2))), 1.0 - tol);
  EXPECT_NEAR(fitted.semi_axes()[2], truth.semi_axes()[2], tol * size);
  const bool swapped = std::abs(rt.col(0).dot(rf.col(0))) < std::abs(rt.col(0).dot(rf.col(1)));
  EXPECT_NEAR(fitted.semi_axes()[swapped ? 1 : 0], truth.semi_axes()[0], tol * size);
  EXPECT_NEAR(fitted.semi_axes()[swapped ? 0 : 1], truth.semi_axes()[1], tol * size);
}

struct Case {
  double e1, e2;
  Eigen::Vector3d axes;
};
const Case kCases[] = {
    {0.3, 1.2, {60, 35, 90}}, {1.5, 0.4, {120, 80, 45}}, {0.8, 1.8, {30, 70, 50}}, {1.2, 0.2, {150, 40, 100}}};
}  // namespace

TEST(Fit, RecoversNoiseFreeCloudsExactly) {
  std::mt19937 g(11);
  for (const Case& c : kCases) {
    const Superquadric truth = Superquadric::with_axes(c.e1, c.e2, c.axes, random_pose(g, 200.0));
    const FitResult r = fit(sample(truth, 1000, g));
    SCOPED_TRACE(std::to_string(c.e1) + " " + std::to_string(c.e2));
    expect_same_parameters(truth, r.shape, 1e-3);
    EXPECT_LT(surface_gap(truth, r.shape), 1e-6);
    EXPECT_LT(r.residual, 1e-6 * c.axes.maxCoeff());
    EXPECT_EQ((r.inlier_probability.array() > 0.5).count(), 1000);
  }
}

TEST(Fit, InvariantToRigidTransformScaleAndOrder) {
  std::mt19937 g(5);
  const Superquadric truth = Superquadric::with_axes(0.6, 1.4, {80, 50, 30}, random_pose(g, 50.0));
  Eigen::Matrix3Xd p = sample(truth, 800, g);
  std::normal_distribution<double> n(0.0, 0.5);  // 0.5 mm noise: a fit that is not exact
  for (Eigen::Index i = 0; i < p.cols(); ++i) p.col(i) += Eigen::Vector3d(n(g), n(g), n(g));
  const FitResult base = fit(p);

  const Eigen::Isometry3d move = random_pose(g, 1000.0);
  const double scale = 0.001;  // mm -> m
  const Eigen::Matrix3Xd moved = scale * (move * p);
  const FitResult other = fit(moved);
  EXPECT_NEAR(other.shape.e1(), base.shape.e1(), 1e-6);
  EXPECT_NEAR(other.shape.e2(), base.shape.e2(), 1e-6);
  // The same solid: the moved, scaled fit carried back equals the first fit.
  const Eigen::Isometry3d back = move.inverse();
  Eigen::Isometry3d carried_pose = Eigen::Isometry3d::Identity();
  carried_pose.linear() = back.linear() * other.shape.pose().linear();
  carried_pose.translation() = back * (other.shape.pose().translation() / scale);
  const Superquadric carried =
      Superquadric::with_axes(other.shape.e1(), other.shape.e2(), other.shape.semi_axes() / scale, carried_pose);
  EXPECT_LT(surface_gap(base.shape, carried), 1e-6);
  EXPECT_NEAR(other.residual / scale, base.residual, 1e-6 * base.residual);

  std::vector<int> order(p.cols());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), g);
  Eigen::Matrix3Xd shuffled(3, p.cols());
  for (Eigen::Index i = 0; i < p.cols(); ++i) shuffled.col(i) = p.col(order[i]);
  const FitResult s = fit(shuffled);
  EXPECT_LT(surface_gap(base.shape, s.shape), 1e-6);
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    EXPECT_NEAR(s.inlier_probability[i], base.inlier_probability[order[i]], 1e-6);
  }
}

TEST(Fit, DeterministicForASeed) {
  std::mt19937 g(9);
  const Superquadric truth = Superquadric::with_axes(1.1, 0.7, {40, 60, 80}, random_pose(g, 10.0));
  Eigen::Matrix3Xd p = sample(truth, 1500, g);  // more than max_search_points: the seed picks the subset
  std::normal_distribution<double> n(0.0, 1.0);
  for (Eigen::Index i = 0; i < p.cols(); ++i) p.col(i) += Eigen::Vector3d(n(g), n(g), n(g));
  FitOptions o;
  o.seed = 42;
  const FitResult a = fit(p, o), b = fit(p, o);
  EXPECT_EQ(a.shape.e1(), b.shape.e1());
  EXPECT_EQ(a.shape.e2(), b.shape.e2());
  EXPECT_EQ(a.shape.semi_axes(), b.shape.semi_axes());
  EXPECT_EQ(a.shape.pose().matrix(), b.shape.pose().matrix());
  EXPECT_EQ(a.inlier_probability, b.inlier_probability);
  EXPECT_EQ(a.iterations, b.iterations);
  // Another seed searches another subset and refines on all points: the same solid to the noise level.
  o.seed = 43;
  EXPECT_LT(surface_gap(a.shape, fit(p, o).shape), 0.01);
  o.max_search_points = 0;
  EXPECT_LT(surface_gap(a.shape, fit(p, o).shape), 0.01);
}

TEST(Fit, RobustToOutliers) {
  std::mt19937 g(3);
  const Superquadric truth = Superquadric::with_axes(0.5, 1.0, {100, 70, 50}, random_pose(g, 100.0));
  const int n = 1200, outliers = 300;  // 20 % of the cloud
  Eigen::Matrix3Xd p = sample(truth, n, g);
  std::normal_distribution<double> noise(0.0, 0.002 * 200.0);
  for (int i = 0; i < n; ++i) p.col(i) += Eigen::Vector3d(noise(g), noise(g), noise(g));
  const Eigen::Vector3d lo = p.rowwise().minCoeff(), hi = p.rowwise().maxCoeff();
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < outliers; ++i) {
    for (int k = 0; k < 3; ++k) p(k, i) = lo[k] + (hi[k] - lo[k]) * u(g);
  }
  const FitResult r = fit(p);
  expect_same_parameters(truth, r.shape, 0.05);
  EXPECT_LT(surface_gap(truth, r.shape), 0.03);
  // Most true outliers are flagged; almost all surface points are kept.
  int caught = 0, kept = 0;
  for (int i = 0; i < n; ++i) (i < outliers ? caught : kept) += r.inlier_probability[i] < 0.5 ? i < outliers : 1;
  EXPECT_GT(caught, outliers * 7 / 10);
  EXPECT_GT(kept, (n - outliers) * 95 / 100);
}

TEST(Fit, RejectsBadInput) {
  auto message = [](const Eigen::Matrix3Xd& p, FitOptions o = FitOptions()) {
    try {
      fit(p, o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  std::mt19937 g(1);
  const Eigen::Matrix3Xd good = sample(Superquadric::with_axes(1.0, 1.0, {10, 20, 30}), 50, g);
  EXPECT_NE(message(good.leftCols(9)).find("at least 10 points"), std::string::npos);
  Eigen::Matrix3Xd nan = good;
  nan(1, 7) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(nan).find("finite"), std::string::npos);
  EXPECT_NE(message(Eigen::Matrix3Xd::Constant(3, 20, 4.0)).find("all equal"), std::string::npos);
  Eigen::Matrix3Xd plane = good;
  plane.row(2).setConstant(3.0);
  EXPECT_NE(message(plane).find("plane"), std::string::npos);
  Eigen::Matrix3Xd line(3, 20);
  for (int i = 0; i < 20; ++i) line.col(i) = Eigen::Vector3d(1, 2, 3) * i;
  EXPECT_NE(message(line).find("line"), std::string::npos);
  FitOptions o;
  o.outlier_ratio = 1.0;
  EXPECT_NE(message(good, o).find("outlier_ratio"), std::string::npos);
}

TEST(Fit, IterationLimitsBoundTheWork) {
  std::mt19937 g(2);
  Eigen::Matrix3Xd p(3, 400);
  std::uniform_real_distribution<double> u(-50.0, 50.0);
  for (int i = 0; i < 400; ++i) p.col(i) = Eigen::Vector3d(u(g), u(g), u(g));  // a solid box of noise
  FitOptions o;
  o.max_em_iterations = 3;
  o.max_lm_iterations = 4;
  o.max_switches = 1;
  const FitResult r = fit(p, o);
  EXPECT_LE(r.em_iterations, 3);
  // The principal-axes start, three turned starts (all spreads are equal here), three candidates.
  EXPECT_LE(r.iterations, (1 + 3 + 3) * 3 * 4);
  EXPECT_TRUE(r.shape.semi_axes().allFinite());
}

TEST(Fit, RecoversTaperedAndBentCloudsExactly) {
  std::mt19937 g(21);
  const Superquadric truth =
      Superquadric::with_axes(0.4, 0.8, {30, 20, 70}, random_pose(g, 50.0)).deformed({0.4, 0.2, 0.008, -1.2});
  const Eigen::Matrix3Xd p = sample(truth, 1000, g);
  FitOptions o;
  o.taper = o.bend = true;
  const FitResult r = fit(p, o);
  EXPECT_LT(r.residual, 1e-6 * 140.0);
  EXPECT_NEAR(r.shape.e1(), 0.4, 1e-3);
  EXPECT_NEAR(r.shape.e2(), 0.8, 1e-3);
  EXPECT_NEAR(r.shape.deformation().k, 0.008, 1e-5);
  // Own z may be flipped (the taper changes sign) and x, y swapped (kx, ky swap): compare magnitudes.
  const Deformation& d = r.shape.deformation();
  EXPECT_NEAR(std::max(std::abs(d.kx), std::abs(d.ky)), 0.4, 1e-3);
  EXPECT_NEAR(std::min(std::abs(d.kx), std::abs(d.ky)), 0.2, 1e-3);
  // The direction the axis curves toward, in the world frame, does not depend on the own frame.
  auto toward = [](const Superquadric& s) {
    const double a = s.deformation().alpha;
    return Eigen::Vector3d(s.pose().linear() * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
  };
  EXPECT_GT(toward(r.shape).dot(toward(truth)), 1.0 - 1e-6);
  for (int i = 0; i < 50; ++i)
    EXPECT_NEAR(r.shape.inside_outside(truth.surface_point(0.03 * i - 0.7, 0.1 * i)), 1.0, 1e-6);
}

TEST(Fit, WithoutDeformationsTheFitIsUndeformed) {
  std::mt19937 g(4);
  const Superquadric truth = Superquadric::with_axes(0.9, 1.3, {40, 60, 30}, random_pose(g, 20.0));
  const Eigen::Matrix3Xd p = sample(truth, 600, g);
  FitOptions o;
  o.taper = o.bend = false;
  const FitResult a = fit(p), b = fit(p, o);
  EXPECT_FALSE(a.shape.is_deformed());
  EXPECT_EQ(a.shape.pose().matrix(), b.shape.pose().matrix());
  EXPECT_EQ(a.shape.semi_axes(), b.shape.semi_axes());
  // Asked for a taper of a shape that has none, the fit finds none.
  o.taper = true;
  const FitResult t = fit(p, o);
  EXPECT_LT(std::abs(t.shape.deformation().kx) + std::abs(t.shape.deformation().ky), 1e-6);
  EXPECT_LT(t.residual, 1e-6 * 120.0);
}
