#include "sqgrasp/fit.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace sqgrasp {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kParams = 11;  // a1 a2 a3 e1 e2 | rotation increment (3) | translation (3)
using Jacobian = Eigen::Matrix<double, kParams, 1>;

// The model in normalised units: semi-axes, exponents and the pose (own frame -> normalised frame).
struct Model {
  Eigen::Vector3d a = Eigen::Vector3d::Ones();
  double e1 = 1.0, e2 = 1.0;
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
};

struct Bounds {
  double e_min = 0.1, e_max = 2.0;
  // Semi-axes in normalised units (the cloud's RMS radius is 1): far outside this range the fit has failed.
  double a_min = 1e-3, a_max = 1e3;
};

// Signed radial distance from x (normalised frame) to the surface along the ray from the centre:
// |p| (1 - F(p)^(-e1/2)), EMS's residual. Unlike Solina-Bajcsy's F^e1 - 1 it is a length, so the Gaussian
// of the inlier model has a meaning (sigma in mm after scaling back) and points far out do not dominate
// through a high power of F. With `jac`, also its derivatives by the 11 parameters (analytic: a numeric
// Jacobian would cost 11 more evaluations of five powers per point).
double radial(const Model& m, const Eigen::Vector3d& x, Jacobian* jac) {
  const Eigen::Vector3d p = m.r.transpose() * (x - m.t);
  const double n = p.norm();
  const double e1 = m.e1, e2 = m.e2;
  const double ex = 2.0 / e2, ez = 2.0 / e1;
  const double ux = std::abs(p[0]) / m.a[0], uy = std::abs(p[1]) / m.a[1], uz = std::abs(p[2]) / m.a[2];
  // Powers through exp(k log u): the logs are needed for the exponents' derivatives anyway, and one
  // exp + one shared log is cheaper than a pow and a log (the per-point cost is these transcendentals).
  const double lx = ux > 0.0 ? std::log(ux) : 0.0, ly = uy > 0.0 ? std::log(uy) : 0.0;
  const double lz = uz > 0.0 ? std::log(uz) : 0.0;
  const double A = ux > 0.0 ? std::exp(ex * lx) : 0.0;
  const double B = uy > 0.0 ? std::exp(ex * ly) : 0.0;
  const double C = uz > 0.0 ? std::exp(ez * lz) : 0.0;
  const double S = A + B;
  const double lnS = S > 0.0 ? std::log(S) : 0.0;
  const double W = S > 0.0 ? std::exp((e2 / e1) * lnS) : 0.0;
  const double F = W + C;
  if (!(F > 1e-300) || !std::isfinite(F)) {
    // At the centre the ray is undefined; count the point as one semi-axis inside, without a gradient.
    if (jac) jac->setZero();
    return F > 1e-300 ? n : -m.a.minCoeff();
  }
  const double lnF = std::log(F);
  const double G = std::exp(-0.5 * e1 * lnF);
  const double r = n * (1.0 - G);
  if (!jac) return r;

  const double dW_dS = S > 0.0 ? (e2 / e1) * W / S : 0.0;
  // d|p_i|^k / dp_i = k A / p_i (sign included); 0 at p_i = 0, where k = 2/e >= 1.
  const Eigen::Vector3d dF_dp(p[0] != 0.0 ? dW_dS * ex * A / p[0] : 0.0, p[1] != 0.0 ? dW_dS * ex * B / p[1] : 0.0,
                              p[2] != 0.0 ? ez * C / p[2] : 0.0);
  const Eigen::Vector3d dF_da(-dW_dS * ex * A / m.a[0], -dW_dS * ex * B / m.a[1], -ez * C / m.a[2]);
  const double dA_de2 = A * lx * (-2.0 / (e2 * e2));
  const double dB_de2 = B * ly * (-2.0 / (e2 * e2));
  const double dF_de2 = W * lnS / e1 + dW_dS * (dA_de2 + dB_de2);
  const double dF_de1 = -W * lnS * e2 / (e1 * e1) + C * lz * (-2.0 / (e1 * e1));
  // G = F^(-e1/2): dG = k dF with k = -(e1/2) G / F, plus the explicit -(ln F / 2) G for e1.
  const double k = -0.5 * e1 * G / F;
  const Eigen::Vector3d dr_dp = (n > 0.0 ? (1.0 - G) / n : 0.0) * p - n * k * dF_dp;
  jac->segment<3>(0) = -n * k * dF_da;
  (*jac)[3] = -n * (k * dF_de1 - 0.5 * lnF * G);
  (*jac)[4] = -n * k * dF_de2;
  // r -> r exp([w]): p -> p + p x w, so dr/dw = dr_dp x p; p = r^T (x - t): dr/dt = -r dr_dp.
  jac->segment<3>(5) = dr_dp.cross(p);
  jac->segment<3>(8) = -(m.r * dr_dp);
  return r;
}

Model apply_step(const Model& m, const Jacobian& d, const Bounds& b) {
  Model out = m;
  for (int i = 0; i < 3; ++i) out.a[i] = std::clamp(m.a[i] + d[i], b.a_min, b.a_max);
  out.e1 = std::clamp(m.e1 + d[3], b.e_min, b.e_max);
  out.e2 = std::clamp(m.e2 + d[4], b.e_min, b.e_max);
  const Eigen::Vector3d w = d.segment<3>(5);
  const double angle = w.norm();
  if (angle > 0.0) {
    // Re-orthonormalised through a quaternion so that rounding never accumulates into a non-rigid pose.
    Eigen::Quaterniond q(m.r * Eigen::AngleAxisd(angle, w / angle).toRotationMatrix());
    out.r = q.normalized().toRotationMatrix();
  }
  out.t = m.t + d.segment<3>(8);
  return out;
}

double weighted_cost(const Model& m, const Eigen::Matrix3Xd& x, const Eigen::VectorXd& z) {
  double c = 0.0;
  for (Eigen::Index i = 0; i < x.cols(); ++i) {
    if (z[i] == 0.0) continue;
    const double r = radial(m, x.col(i), nullptr);
    c += z[i] * r * r;
  }
  return c;
}

// The M-step: a bounded Levenberg-Marquardt on sum z_i r_i^2 with Marquardt's diagonal scaling. Written here
// rather than taken from Eigen's unsupported LevenbergMarquardt because the fit needs box bounds on e1, e2
// and the axes and a rotation updated on the manifold (r exp([w]), re-linearised every step), neither of
// which that solver offers; and 11 parameters make the normal equations (an 11 x 11 LDLT) the cheap part.
// Returns the steps taken; `cost` is updated.
int levenberg_marquardt(Model& m, const Eigen::Matrix3Xd& x, const Eigen::VectorXd& z, const Bounds& b, int max_steps,
                        double& cost) {
  double lambda = 1e-3;
  int steps = 0;
  Jacobian j;
  for (; steps < max_steps; ++steps) {
    Eigen::Matrix<double, kParams, kParams> h = Eigen::Matrix<double, kParams, kParams>::Zero();
    Jacobian g = Jacobian::Zero();
    cost = 0.0;
    for (Eigen::Index i = 0; i < x.cols(); ++i) {
      if (z[i] == 0.0) continue;
      const double r = radial(m, x.col(i), &j);
      h.selfadjointView<Eigen::Lower>().rankUpdate(j, z[i]);
      g += z[i] * r * j;
      cost += z[i] * r * r;
    }
    h = h.selfadjointView<Eigen::Lower>();
    if (!(cost > 1e-30)) break;  // an exact fit: nothing left to reduce
    bool accepted = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Eigen::Matrix<double, kParams, kParams> damped = h;
      for (int k = 0; k < kParams; ++k) damped(k, k) += lambda * std::max(h(k, k), 1e-12);
      const Jacobian d = damped.ldlt().solve(-g);
      if (!d.allFinite()) {
        lambda *= 4.0;
        continue;
      }
      const Model trial = apply_step(m, d, b);
      const double c = weighted_cost(trial, x, z);
      if (c < cost) {
        const double gain = (cost - c) / cost;
        m = trial;
        cost = c;
        lambda = std::max(lambda / 3.0, 1e-12);
        accepted = true;
        // Converged to the tolerance that matters: EM re-weights next, so polishing further is wasted.
        if (gain < 1e-6) return steps + 1;
      } else {
        lambda *= 4.0;
      }
    }
    if (!accepted) break;  // no descent from here: a minimum up to the damping's resolution
  }
  return steps;
}

// The Gaussian-uniform mixture of EMS: an inlier is a 3-D isotropic Gaussian of variance sigma2 about its
// surface point, an outlier uniform with density 1 / volume; w0 the outlier prior.
struct Mixture {
  double w0, log_uniform;  // log(w0 / volume)
};

// Posterior inlier probabilities and the log-likelihood of all points, in log space so that a tiny sigma
// (noise-free clouds) underflows nothing.
double e_step(const Mixture& mix, double sigma2, const Eigen::VectorXd& r, Eigen::VectorXd& z) {
  const double log_norm = -1.5 * std::log(2.0 * kPi * sigma2);
  const double log_in = std::log1p(-mix.w0);
  double loglik = 0.0;
  for (Eigen::Index i = 0; i < r.size(); ++i) {
    const double li = log_in + log_norm - r[i] * r[i] / (2.0 * sigma2);
    if (mix.w0 <= 0.0) {
      z[i] = 1.0;
      loglik += li;
      continue;
    }
    const double lo = mix.log_uniform;
    const double hi = std::max(li, lo);
    const double total = hi + std::log(std::exp(li - hi) + std::exp(lo - hi));
    z[i] = std::exp(li - total);
    loglik += total;
  }
  return loglik;
}

void residuals(const Model& m, const Eigen::Matrix3Xd& x, Eigen::VectorXd& r) {
  for (Eigen::Index i = 0; i < x.cols(); ++i) r[i] = radial(m, x.col(i), nullptr);
}

struct EmOutcome {
  Model model;
  Eigen::VectorXd z;
  double sigma2 = 0.0, loglik = -std::numeric_limits<double>::infinity();
  int em_iterations = 0, lm_steps = 0;
};

// Variance floor (normalised units): noise-free clouds drive sigma to 0; below this the likelihood is
// rounding, and a floor keeps log(sigma2) finite.
constexpr double kSigma2Floor = 1e-18;
// Mean squared residual (normalised units) of a fit counted as exact: no candidate can beat it.
constexpr double kExactCost = 1e-18;
// Principal variances within this ratio count as equal (the turn between those axes is not determined).
constexpr double kEqualSpreads = 0.7;

EmOutcome run_em(const Model& start, const Eigen::Matrix3Xd& x, const Mixture& mix, const Bounds& b,
                 const FitOptions& o, double sigma2 = 0.0) {
  const Eigen::Index n = x.cols();
  EmOutcome out;
  out.model = start;
  Eigen::VectorXd r(n);
  residuals(out.model, x, r);
  out.z = Eigen::VectorXd::Ones(n);
  // The first variance from all points equally: wide enough that the E-step keeps most of the cloud.
  // (or the caller's, when refining a solution found on a subset).
  out.sigma2 = std::max(sigma2 > 0.0 ? sigma2 : r.squaredNorm() / (3.0 * double(n)), kSigma2Floor);
  double previous = std::numeric_limits<double>::infinity();
  for (int it = 0; it < o.max_em_iterations; ++it) {
    Eigen::VectorXd z(n);
    e_step(mix, out.sigma2, r, z);
    const double zsum = z.sum();
    if (!(zsum >= kParams)) break;  // fewer effective inliers than parameters: keep the last solution
    out.z = z;
    double cost = 0.0;
    out.lm_steps += levenberg_marquardt(out.model, x, out.z, b, o.max_lm_iterations, cost);
    out.em_iterations = it + 1;
    residuals(out.model, x, r);
    out.sigma2 = std::max(out.z.dot(r.cwiseProduct(r)) / (3.0 * zsum), kSigma2Floor);
    const double change = std::abs(previous - cost) / std::max(previous, 1e-300);
    previous = cost;
    // Stop at EMS's relative tolerance, or at an exact fit (RMS residual 1e-9 of the cloud's radius:
    // beyond it the relative change is rounding noise).
    if (cost / zsum < kExactCost || change < o.em_tolerance) break;
  }
  out.loglik = e_step(mix, out.sigma2, r, out.z);
  return out;
}

// Candidates that describe the same or a similar solid with other parameters (EMS's switching), from
// which the descent may reach a better optimum: the e1 axis moved to either other axis (a cyclic
// permutation keeps the frame right-handed; the profile through the new e1 axis had exponent e2 and the
// new cross-section e1, so they swap), and a 45-degree turn about the e1 axis with e2 -> 2 - e2 (a
// square cross-section turned is near a diamond, and back; its half-widths scale by sqrt 2).
std::vector<Model> switch_candidates(const Model& m, const Bounds& b) {
  std::vector<Model> out;
  for (int shift = 1; shift <= 2; ++shift) {
    Model c = m;
    for (int k = 0; k < 3; ++k) {
      c.r.col(k) = m.r.col((k + shift) % 3);
      c.a[k] = m.a[(k + shift) % 3];
    }
    std::swap(c.e1, c.e2);
    out.push_back(c);
  }
  Model c = m;
  c.r = m.r * Eigen::AngleAxisd(kPi / 4.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double mean = 0.5 * (m.a[0] + m.a[1]);
  const double scale = m.e2 < 1.0 ? std::sqrt(2.0) : 1.0 / std::sqrt(2.0);
  c.a[0] = c.a[1] = std::clamp(mean * scale, b.a_min, b.a_max);
  c.e2 = std::clamp(2.0 - m.e2, b.e_min, b.e_max);
  out.push_back(c);
  return out;
}

// The search subset: the m points with the smallest pseudo-random key. The key hashes functions of the
// normalised point that a sign flip or a reordering of the principal axes leaves unchanged (sum |x_k|,
// |x|^2, |x1 x2 x3|), so the subset is a function of the point set, not of its frame or order; the seed
// shifts the hash. Ties at the cut are broken by index, which only matters for duplicated points.
std::vector<Eigen::Index> search_subset(const Eigen::Matrix3Xd& x, int m, std::uint64_t seed) {
  const Eigen::Index n = x.cols();
  std::vector<Eigen::Index> idx(n);
  for (Eigen::Index i = 0; i < n; ++i) idx[i] = i;
  if (m <= 0 || n <= m) return idx;
  const double shift = double(seed % 1000003) * 0.6180339887498949;
  std::vector<double> key(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = x.col(i);
    const double h =
        std::sin(12.9898 * p.cwiseAbs().sum() + 78.233 * p.squaredNorm() + 37.719 * std::abs(p.prod()) + shift) *
        43758.5453;
    key[i] = h - std::floor(h);
  }
  std::nth_element(idx.begin(), idx.begin() + m, idx.end(),
                   [&](Eigen::Index a, Eigen::Index b) { return key[a] < key[b] || (key[a] == key[b] && a < b); });
  idx.resize(m);
  std::sort(idx.begin(), idx.end());
  return idx;
}

void require_option(bool ok, const char* name, double value, const char* allowed) {
  if (ok) return;
  std::ostringstream s;
  s << "fit: option " << name << " = " << value << " is out of range: allowed " << allowed;
  throw std::invalid_argument(s.str());
}

}  // namespace

FitResult fit(const Eigen::Matrix3Xd& points, const FitOptions& o) {
  require_option(o.outlier_ratio >= 0.0 && o.outlier_ratio < 1.0, "outlier_ratio", o.outlier_ratio,
                 "0 <= outlier_ratio < 1");
  require_option(o.max_em_iterations >= 1 && o.max_em_iterations <= 100000, "max_em_iterations", o.max_em_iterations,
                 "1 <= max_em_iterations <= 100000");
  require_option(o.em_tolerance > 0.0 && o.em_tolerance < 1.0, "em_tolerance", o.em_tolerance, "0 < em_tolerance < 1");
  require_option(o.max_switches >= 0 && o.max_switches <= 100, "max_switches", o.max_switches,
                 "0 <= max_switches <= 100");
  require_option(o.max_lm_iterations >= 1 && o.max_lm_iterations <= 100000, "max_lm_iterations", o.max_lm_iterations,
                 "1 <= max_lm_iterations <= 100000");
  require_option(o.max_search_points >= 0, "max_search_points", o.max_search_points, "0 <= max_search_points");
  require_option(o.min_exponent > 0.0 && o.min_exponent <= 1.0, "min_exponent", o.min_exponent,
                 "0 < min_exponent <= 1");

  const Eigen::Index n = points.cols();
  if (n < 10) {
    std::ostringstream s;
    s << "fit: points must hold at least 10 points (a superquadric has 11 parameters), got " << n;
    throw std::invalid_argument(s.str());
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!points.col(i).allFinite()) {
      std::ostringstream s;
      s << "fit: points must be finite, got a NaN or infinite coordinate at point " << i;
      throw std::invalid_argument(s.str());
    }
  }

  // Normalise: centroid at the origin, principal axes as the frame, RMS radius 1. Every later choice
  // depends on the points only through this frame, which moves with the cloud: frame and scale invariance.
  const Eigen::Vector3d centroid = points.rowwise().mean();
  const Eigen::Matrix3Xd centred = points.colwise() - centroid;
  const double scale = std::sqrt(centred.squaredNorm() / double(n));
  if (!(scale > 0.0) || scale <= 1e-12 * std::max(1.0, centroid.cwiseAbs().maxCoeff())) {
    throw std::invalid_argument("fit: points are all equal (no extent to fit a superquadric to)");
  }
  const Eigen::Matrix3d cov = centred * centred.transpose() / (double(n) * scale * scale);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Eigen::Vector3d lambda = eig.eigenvalues();  // ascending
  if (!(lambda[0] > 1e-12 * lambda[2])) {
    std::ostringstream s;
    s << "fit: points lie on a " << (lambda[1] > 1e-12 * lambda[2] ? "plane" : "line") << " (principal spreads "
      << std::sqrt(std::max(lambda[0], 0.0)) << ", " << std::sqrt(std::max(lambda[1], 0.0)) << ", "
      << std::sqrt(lambda[2]) << " of the RMS radius): a superquadric needs a solid's surface";
    throw std::invalid_argument(s.str());
  }
  // Axis order: the largest spread first and the smallest along z; axis signs from the third moment so
  // that the frame is a function of the point set (a sign left to the solver would be arbitrary).
  Eigen::Matrix3d frame;
  frame.col(0) = eig.eigenvectors().col(2);
  frame.col(1) = eig.eigenvectors().col(1);
  Eigen::Matrix3Xd x(3, n);
  for (int k = 0; k < 2; ++k) {
    const Eigen::RowVectorXd proj = frame.col(k).transpose() * centred / scale;
    if (proj.array().cube().sum() < 0.0) frame.col(k) = -frame.col(k);
  }
  frame.col(2) = frame.col(0).cross(frame.col(1));
  x = frame.transpose() * centred / scale;

  Bounds bounds;
  bounds.e_min = o.min_exponent;
  Mixture mix{o.outlier_ratio, 0.0};
  const Eigen::Vector3d lo = x.rowwise().minCoeff(), hi = x.rowwise().maxCoeff();
  const double volume = std::max((hi - lo).prod(), 1e-300);
  mix.log_uniform = o.outlier_ratio > 0.0 ? std::log(o.outlier_ratio / volume) : 0.0;

  // Initial guess: an ellipsoid at the centroid along the principal axes; sqrt(3 var) is the semi-axis of
  // a sphere's surface sampled uniformly, and near it for other shapes.
  Model start;
  for (int k = 0; k < 3; ++k) {
    start.a[k] = std::clamp(std::sqrt(3.0 * x.row(k).squaredNorm() / double(n)), bounds.a_min, bounds.a_max);
  }
  const std::vector<Eigen::Index> subset = search_subset(x, o.max_search_points, o.seed);
  const bool searched_all = Eigen::Index(subset.size()) == n;
  Eigen::Matrix3Xd xs(3, Eigen::Index(subset.size()));
  for (std::size_t i = 0; i < subset.size(); ++i) xs.col(Eigen::Index(i)) = x.col(subset[i]);
  EmOutcome best = run_em(start, xs, mix, bounds, o);
  int total_steps = best.lm_steps, switches = 0;
  // Two nearly equal principal spreads leave the frame's turn about the third axis undetermined (a square
  // box's cross-section has isotropic covariance), and a start 45 degrees off its faces converges to a
  // rounded, wrong solid. Such pairs also start from the frame turned 45 degrees about the third axis.
  for (int k = 0; k < 3; ++k) {
    const double si = x.row((k + 1) % 3).squaredNorm(), sj = x.row((k + 2) % 3).squaredNorm();
    if (std::min(si, sj) < kEqualSpreads * std::max(si, sj)) continue;
    Model turned = start;
    turned.r = Eigen::AngleAxisd(kPi / 4.0, Eigen::Vector3d::Unit(k)).toRotationMatrix();
    EmOutcome e = run_em(turned, xs, mix, bounds, o);
    total_steps += e.lm_steps;
    if (e.loglik > best.loglik + 1e-6 * double(xs.cols())) best = std::move(e);
  }
  for (int round = 0; round < o.max_switches && best.sigma2 * 3.0 > kExactCost; ++round) {
    bool improved = false;
    EmOutcome round_best = best;
    for (const Model& c : switch_candidates(best.model, bounds)) {
      EmOutcome e = run_em(c, xs, mix, bounds, o);
      total_steps += e.lm_steps;
      // A clear gain only (relative to the number of points): equal likelihoods are the same solid.
      if (e.loglik > round_best.loglik + 1e-6 * double(xs.cols())) {
        round_best = std::move(e);
        improved = true;
      }
    }
    if (!improved) break;
    best = std::move(round_best);
    ++switches;
  }
  if (!searched_all) {
    // Refine on every point from the subset's solution and its noise level.
    const int em_subset = best.em_iterations;
    best = run_em(best.model, x, mix, bounds, o, best.sigma2);
    total_steps += best.lm_steps;
    best.em_iterations += em_subset;
  }

  // Back to the input frame and units.
  const Model& m = best.model;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Quaterniond q(frame * m.r);
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = centroid + scale * (frame * m.t);
  FitResult result{Superquadric::with_axes(m.e1, m.e2, scale * m.a, pose),
                   best.z,
                   0.0,
                   total_steps,
                   best.em_iterations,
                   switches,
                   scale * std::sqrt(best.sigma2)};
  Eigen::VectorXd r(n);
  residuals(m, x, r);
  double sum = 0.0;
  Eigen::Index count = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (best.z[i] > 0.5) {
      sum += r[i] * r[i];
      ++count;
    }
  }
  result.residual = count > 0 ? scale * std::sqrt(sum / double(count)) : std::numeric_limits<double>::quiet_NaN();
  return result;
}

}  // namespace sqgrasp
