#include "sqgrasp/fit.hpp"

#include "detail/deformation.hpp"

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
constexpr int kParams = 11;          // a1 a2 a3 e1 e2 | rotation increment (3) | translation (3)
constexpr int kDeformedParams = 15;  // the same | taper kx, ky | bending vector (2)
template <int P>
using Step = Eigen::Matrix<double, P, 1>;
template <int P>
using Hessian = Eigen::Matrix<double, P, P>;
template <int P>
using JacobianRows = Eigen::Matrix<double, Eigen::Dynamic, P>;

// The model in normalised units: semi-axes, exponents, the pose (own frame -> normalised frame) and the
// deformation. Bending is the vector k (cos alpha, sin alpha) rather than (k, alpha): the residual is
// smooth in it through k = 0, where alpha is undetermined, so the fit can start unbent.
struct Model {
  Eigen::Vector3d a = Eigen::Vector3d::Ones();
  double e1 = 1.0, e2 = 1.0;
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  double kx = 0.0, ky = 0.0;
  Eigen::Vector2d bend = Eigen::Vector2d::Zero();
};

detail::DeformationMap deformation_map(const Model& m) {
  const double k = m.bend.norm();
  return {m.kx, m.ky, m.a[2], k, k > 0.0 ? m.bend[0] / k : 1.0, k > 0.0 ? m.bend[1] / k : 0.0};
}

struct Bounds {
  double e_min = 0.1, e_max = 2.0;
  // Semi-axes in normalised units (the cloud's RMS radius is 1): far outside this range the fit has failed.
  double a_min = 1e-3, a_max = 1e3;
  // Which deformations the deformed model fits (the others stay 0).
  bool taper = false, bend = false;
  // Bending is held to this share of the largest curvature a superquadric admits (Superquadric::deformed).
  double bend_margin = 0.95;
};

// The radial residual of every point at one model, with what its Jacobian needs, as arrays over the
// points. The residual is EMS's signed radial distance from a point p (own frame) to the surface along the
// ray from the centre, |p| (1 - F(p)^(-e1/2)): unlike Solina-Bajcsy's F^e1 - 1 it is a length, so the
// Gaussian of the inlier model has a meaning (sigma in mm after scaling back) and points far out do not
// dominate through a high power of F. Its cost is the transcendentals (the powers of F), so they are taken
// for the whole array at once (Eigen's SIMD log and exp: several times faster than a libm call per point)
// and in log space: log F from the three logs |p_k| / a_k by two log-sum-exps, which also give the shares
// A / S and W / F that the analytic Jacobian is written in (8 transcendentals a point instead of 10).
struct Radial {
  Eigen::ArrayXd px, py, pz, n;  // the points in the model's own frame, |p|
  Eigen::ArrayXd lx, ly, lz;     // log(|p_k| / a_k), floored
  Eigen::ArrayXd as, bs;         // A / S, B / S: A = (|px| / a1)^(2/e2), B = (|py| / a2)^(2/e2), S = A + B
  Eigen::ArrayXd wf, cf;         // W / F, C / F: W = S^(e2/e1), C = (|pz| / a3)^(2/e1), F = W + C
  Eigen::ArrayXd lns, lnf, g;    // log S, log F, F^(-e1/2)
  Eigen::ArrayXd r;              // the residual
  Eigen::Array<bool, Eigen::Dynamic, 1> valid;  // false at the centre, where the ray is undefined
  Eigen::ArrayXd qx, qy, qz;                    // deformed models only: the points in the own frame before undeforming
};

// log(e^u + e^v) and the shares e^u / (e^u + e^v), e^v / (e^u + e^v), without overflow.
void log_add(const Eigen::ArrayXd& u, const Eigen::ArrayXd& v, Eigen::ArrayXd& sum, Eigen::ArrayXd& share_u,
             Eigen::ArrayXd& share_v) {
  const Eigen::ArrayXd t = (-(u - v).abs()).exp();  // the smaller term over the larger, in (0, 1]
  const Eigen::ArrayXd inv = (1.0 + t).inverse();
  sum = u.max(v) + (1.0 + t).log();
  share_u = (u >= v).select(inv, t * inv);
  share_v = (u >= v).select(t * inv, inv);
}

// The points as three contiguous coordinate arrays (n x 3, column-major), as the array code reads them.
using Cloud = Eigen::Array<double, Eigen::Dynamic, 3>;

// The residual at model m of every point, from its coordinates in the (undeformed) own frame o.px, py, pz.
void radial_core(const Model& m, Radial& o) {
  // A coordinate of exactly 0 would give log 0; floored, its power is ~1e-300 (nothing, next to the
  // others) and every product stays finite.
  constexpr double kFloor = 1e-300;
  o.n = (o.px.square() + o.py.square() + o.pz.square()).sqrt();
  o.lx = (o.px.abs() / m.a[0]).max(kFloor).log();
  o.ly = (o.py.abs() / m.a[1]).max(kFloor).log();
  o.lz = (o.pz.abs() / m.a[2]).max(kFloor).log();
  const double ex = 2.0 / m.e2, ez = 2.0 / m.e1;
  log_add(ex * o.lx, ex * o.ly, o.lns, o.as, o.bs);
  log_add((m.e2 / m.e1) * o.lns, ez * o.lz, o.lnf, o.wf, o.cf);
  o.g = (-0.5 * m.e1 * o.lnf).exp();
  // At the centre (or so near it that F^(-e1/2) overflows) count the point as one semi-axis inside.
  o.valid = o.g.isFinite() && o.n > 0.0;
  o.r = o.valid.select(o.n * (1.0 - o.g), -m.a.minCoeff());
}

void own_frame(const Model& m, const Cloud& x, Eigen::ArrayXd& px, Eigen::ArrayXd& py, Eigen::ArrayXd& pz) {
  const Eigen::Matrix3d& r = m.r;
  const Eigen::Vector3d& t = m.t;
  px = r(0, 0) * (x.col(0) - t[0]) + r(1, 0) * (x.col(1) - t[1]) + r(2, 0) * (x.col(2) - t[2]);
  py = r(0, 1) * (x.col(0) - t[0]) + r(1, 1) * (x.col(1) - t[1]) + r(2, 1) * (x.col(2) - t[2]);
  pz = r(0, 2) * (x.col(0) - t[0]) + r(1, 2) * (x.col(1) - t[1]) + r(2, 2) * (x.col(2) - t[2]);
}

void evaluate(const Model& m, const Cloud& x, Radial& o) {
  own_frame(m, x, o.px, o.py, o.pz);
  radial_core(m, o);
}

// The residual of a deformed model: the point q (own frame) is undeformed to p, moved along the ray from
// the centre onto the undeformed surface (g p) and deformed again; the residual is the length |q - D(g p)|,
// signed as |p| (1 - g) is (negative inside). Without a deformation this is the radial residual itself;
// with one it stays a distance in the cloud's units, so the inlier Gaussian keeps its meaning where the
// deformation stretches or squeezes the solid (a residual taken before deforming again would not).
void evaluate_deformed(const Model& m, const Cloud& x, Radial& o) {
  own_frame(m, x, o.qx, o.qy, o.qz);
  const detail::DeformationMap d = deformation_map(m);
  const Eigen::Index n = o.qx.size();
  o.px.resize(n);
  o.py.resize(n);
  o.pz.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = detail::undeform(d, Eigen::Vector3d(o.qx[i], o.qy[i], o.qz[i]));
    o.px[i] = p[0];
    o.py[i] = p[1];
    o.pz[i] = p[2];
  }
  radial_core(m, o);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!o.valid[i]) continue;
    const double g = o.g[i];
    const Eigen::Vector3d s = detail::deform(d, g * Eigen::Vector3d(o.px[i], o.py[i], o.pz[i]));
    const double len = (Eigen::Vector3d(o.qx[i], o.qy[i], o.qz[i]) - s).norm();
    o.r[i] = g < 1.0 ? len : -len;
  }
}

template <int P>
void evaluate(const Model& m, const Cloud& x, Radial& o) {
  if constexpr (P == kDeformedParams) {
    evaluate_deformed(m, x, o);
  } else {
    evaluate(m, x, o);
  }
}

// sum z J^T J and sum z r J from the Jacobian rows `j` (which it scales; rows of invalid points are zeroed).
template <int P>
void accumulate(const Radial& o, const Eigen::ArrayXd& z, JacobianRows<P>& j, Hessian<P>& h, Step<P>& g) {
  for (Eigen::Index i = 0; i < j.rows(); ++i) {
    if (!o.valid[i]) j.row(i).setZero();
  }
  // sum z J^T J as (sqrt(z) J)^T (sqrt(z) J): a symmetric rank-n update computes one triangle only.
  const Eigen::ArrayXd sz = z.sqrt();
  j.array().colwise() *= sz;
  h.setZero();
  h.template selfadjointView<Eigen::Lower>().rankUpdate(j.transpose());
  h.template triangularView<Eigen::StrictlyUpper>() = h.transpose();
  g.noalias() = j.transpose() * (sz * o.r).matrix();
}

// The Gauss-Newton normal equations sum z J^T J and sum z r J at the model `o` was evaluated at; `j` is
// the caller's workspace (n x 11, kept across steps so that each does not allocate it again).
void normal_equations(const Model& m, const Radial& o, const Eigen::ArrayXd& z, JacobianRows<kParams>& j,
                      Hessian<kParams>& h, Step<kParams>& g) {
  const Eigen::Index n = o.r.size();
  const double e1 = m.e1, e2 = m.e2;
  const Eigen::ArrayXd ng = o.n * o.g;
  const Eigen::ArrayXd qa = o.wf * o.as, qb = o.wf * o.bs;  // (W/F)(A/S), (W/F)(B/S)
  // dF/dp_k / F: |p_k|^(2/e) has derivative (2/e) power / p_k (sign included); 0 on the axis (2/e >= 1).
  const Eigen::ArrayXd radial = (o.n > 0.0).select((1.0 - o.g) / o.n, 0.0);
  const Eigen::ArrayXd dx = radial * o.px + ng * (o.px != 0.0).select(qa / o.px, 0.0);
  const Eigen::ArrayXd dy = radial * o.py + ng * (o.py != 0.0).select(qb / o.py, 0.0);
  const Eigen::ArrayXd dz = radial * o.pz + ng * (o.pz != 0.0).select(o.cf / o.pz, 0.0);
  j.resize(n, kParams);
  // r = |p| (1 - G), G = F^(-e1/2): dr = -|p| dG = (e1/2) |p| G dF/F (+ |p| G log F / 2 for e1).
  j.col(0) = -ng * qa / m.a[0];
  j.col(1) = -ng * qb / m.a[1];
  j.col(2) = -ng * o.cf / m.a[2];
  j.col(3) = 0.5 * ng * (o.lnf - (e2 / e1) * o.wf * o.lns - (2.0 / e1) * o.cf * o.lz);
  j.col(4) = 0.5 * ng * (o.wf * o.lns - (2.0 / e2) * (qa * o.lx + qb * o.ly));
  // r -> r exp([w]): p -> p + p x w, so dr/dw = dr_dp x p; p = r^T (x - t): dr/dt = -r dr_dp.
  j.col(5) = dy * o.pz - dz * o.py;
  j.col(6) = dz * o.px - dx * o.pz;
  j.col(7) = dx * o.py - dy * o.px;
  for (int k = 0; k < 3; ++k) j.col(8 + k) = -(m.r(k, 0) * dx + m.r(k, 1) * dy + m.r(k, 2) * dz);
  accumulate(o, z, j, h, g);
}

// The model with parameter k moved by h (no bounds: a difference quotient at a bound looks past it).
Model perturbed(const Model& m, int k, double h) {
  Model out = m;
  if (k < 3) {
    out.a[k] += h;
  } else if (k == 3) {
    out.e1 += h;
  } else if (k == 4) {
    out.e2 += h;
  } else if (k < 8) {
    out.r = m.r * Eigen::AngleAxisd(h, Eigen::Vector3d::Unit(k - 5)).toRotationMatrix();
  } else if (k < 11) {
    out.t[k - 8] += h;
  } else if (k == 11) {
    out.kx += h;
  } else if (k == 12) {
    out.ky += h;
  } else {
    out.bend[k - 13] += h;
  }
  return out;
}

bool is_free(const Bounds& b, int k) { return k < kParams || (k < 13 ? b.taper : b.bend); }

// The normal equations of a deformed model, by forward differences: the residual goes through the inverse
// deformation, the radial projection and the deformation again, whose analytic derivatives by all 15
// parameters would be long and easy to get wrong; the cost is 15 more evaluations a step, paid only by
// fits that ask for deformations. Parameters not fitted get zero columns and a unit diagonal (no step).
void normal_equations(const Model& m, const Radial& o, const Cloud& x, const Eigen::ArrayXd& z, const Bounds& b,
                      JacobianRows<kDeformedParams>& j, Hessian<kDeformedParams>& h, Step<kDeformedParams>& g) {
  // About sqrt(machine epsilon) of the parameters' scale (normalised units: semi-axes near 1).
  constexpr double kStep = 1e-7;
  j.resize(o.r.size(), kDeformedParams);
  Radial moved;
  for (int k = 0; k < kDeformedParams; ++k) {
    if (!is_free(b, k)) {
      j.col(k).setZero();
      continue;
    }
    const double step = k < 3 ? kStep * std::max(1.0, m.a[k]) : kStep;
    evaluate_deformed(perturbed(m, k, step), x, moved);
    j.col(k) = (moved.r - o.r) / step;
  }
  accumulate(o, z, j, h, g);
  for (int k = 0; k < kDeformedParams; ++k) {
    if (!is_free(b, k)) h(k, k) = 1.0;
  }
}

// Holds the bending to Superquadric::deformed's limits (the radius of curvature beyond the tapered
// cross-section, the ends apart), with a margin; its direction is kept.
void limit_bend(Model& m, const Bounds& b) {
  const double k = m.bend.norm();
  if (!(k > 0.0)) return;
  const double reach = m.a[0] * (1.0 + std::abs(m.kx)) * std::abs(m.bend[0]) / k +
                       m.a[1] * (1.0 + std::abs(m.ky)) * std::abs(m.bend[1]) / k;
  const double k_max = b.bend_margin * std::min(1.0 / reach, kPi / m.a[2]);
  if (k > k_max) m.bend *= k_max / k;
}

// Moment estimates of the deformations in m's own frame, for a start: bending moves the centre of each
// cross-section by about k z^2 / 2 toward alpha, tapering scales its half-widths by 1 + k z / a3. Least
// squares of the centre (x, y) and of the widths |x - centre|, |y - centre| on (1, s, s^2), s = z / a3,
// over the points with |s| < 1, read them off the cloud.
void estimate_deformation(Model& m, const Cloud& x, const Bounds& b) {
  Eigen::ArrayXd px, py, pz;
  own_frame(m, x, px, py, pz);
  const Eigen::ArrayXd s = pz / m.a[2];
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 3, 2> atc = Eigen::Matrix<double, 3, 2>::Zero(), atw = atc;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (!(std::abs(s[i]) < 1.0)) continue;
    const Eigen::Vector3d row(1.0, s[i], s[i] * s[i]);
    ata += row * row.transpose();
    atc.col(0) += px[i] * row;
    atc.col(1) += py[i] * row;
  }
  if (!(std::abs(ata.determinant()) > 1e-12)) return;  // too few points spread along z
  const Eigen::LDLT<Eigen::Matrix3d> solver(ata);
  const Eigen::Matrix<double, 3, 2> centre = solver.solve(atc);
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (!(std::abs(s[i]) < 1.0)) continue;
    const Eigen::Vector3d row(1.0, s[i], s[i] * s[i]);
    atw.col(0) += std::abs(px[i] - row.dot(centre.col(0))) * row;
    atw.col(1) += std::abs(py[i] - row.dot(centre.col(1))) * row;
  }
  const Eigen::Matrix<double, 3, 2> width = solver.solve(atw);
  if (b.taper) {
    // Held inside (-0.9, 0.9): an estimate at the bound would leave the descent no room.
    if (width(0, 0) > 0.0) m.kx = std::clamp(width(1, 0) / width(0, 0), -0.9, 0.9);
    if (width(0, 1) > 0.0) m.ky = std::clamp(width(1, 1) / width(0, 1), -0.9, 0.9);
  }
  if (b.bend) {
    m.bend = 2.0 * centre.row(2).transpose() / (m.a[2] * m.a[2]);
    if (!m.bend.allFinite()) m.bend.setZero();
    limit_bend(m, b);
  }
}

template <int P>
Model apply_step(const Model& m, const Step<P>& d, const Bounds& b) {
  Model out = m;
  for (int i = 0; i < 3; ++i) out.a[i] = std::clamp(m.a[i] + d[i], b.a_min, b.a_max);
  out.e1 = std::clamp(m.e1 + d[3], b.e_min, b.e_max);
  out.e2 = std::clamp(m.e2 + d[4], b.e_min, b.e_max);
  const Eigen::Vector3d w = d.template segment<3>(5);
  const double angle = w.norm();
  if (angle > 0.0) {
    // Re-orthonormalised through a quaternion so that rounding never accumulates into a non-rigid pose.
    Eigen::Quaterniond q(m.r * Eigen::AngleAxisd(angle, w / angle).toRotationMatrix());
    out.r = q.normalized().toRotationMatrix();
  }
  out.t = m.t + d.template segment<3>(8);
  if constexpr (P == kDeformedParams) {
    if (b.taper) {
      out.kx = std::clamp(m.kx + d[11], -1.0, 1.0);
      out.ky = std::clamp(m.ky + d[12], -1.0, 1.0);
    }
    if (b.bend) {
      out.bend = m.bend + d.template segment<2>(13);
      limit_bend(out, b);
    }
  }
  return out;
}

double weighted_cost(const Radial& o, const Eigen::ArrayXd& z) { return (z * o.r.square()).sum(); }

// The M-step: a bounded Levenberg-Marquardt on sum z_i r_i^2 with Marquardt's diagonal scaling. Written here
// rather than taken from Eigen's unsupported LevenbergMarquardt because the fit needs box bounds on e1, e2
// and the axes and a rotation updated on the manifold (r exp([w]), re-linearised every step), neither of
// which that solver offers; and 11 parameters make the normal equations (an 11 x 11 LDLT) the cheap part.
// `cur` holds the residuals at `m` on entry and on return, so each trial costs one evaluation (its
// intermediates then give the next Jacobian without a transcendental). Returns the steps taken; `cost` is
// updated.
template <int P>
int levenberg_marquardt(Model& m, const Cloud& x, const Eigen::ArrayXd& z, const Bounds& b, int max_steps, Radial& cur,
                        double& cost) {
  double lambda = 1e-3;
  int steps = 0;
  Hessian<P> h;
  Step<P> g;
  Radial trial_r;
  JacobianRows<P> rows;
  cost = weighted_cost(cur, z);
  for (; steps < max_steps; ++steps) {
    if (!(cost > 1e-30)) break;  // an exact fit: nothing left to reduce
    if constexpr (P == kDeformedParams) {
      normal_equations(m, cur, x, z, b, rows, h, g);
    } else {
      normal_equations(m, cur, z, rows, h, g);
    }
    bool accepted = false;
    for (int tries = 0; tries < 12 && !accepted; ++tries) {
      Hessian<P> damped = h;
      for (int k = 0; k < P; ++k) damped(k, k) += lambda * std::max(h(k, k), 1e-12);
      const Step<P> d = damped.ldlt().solve(-g);
      if (!d.allFinite()) {
        lambda *= 4.0;
        continue;
      }
      const Model trial = apply_step<P>(m, d, b);
      evaluate<P>(trial, x, trial_r);
      const double c = weighted_cost(trial_r, z);
      if (c < cost) {
        const double gain = (cost - c) / cost;
        m = trial;
        std::swap(cur, trial_r);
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
double e_step(const Mixture& mix, double sigma2, const Eigen::ArrayXd& r, Eigen::ArrayXd& z) {
  const double log_norm = -1.5 * std::log(2.0 * kPi * sigma2);
  const double log_in = std::log1p(-mix.w0);
  const Eigen::ArrayXd li = log_in + log_norm - r.square() / (2.0 * sigma2);
  if (mix.w0 <= 0.0) {
    z.setOnes(r.size());
    return li.sum();
  }
  Eigen::ArrayXd total, outlier;
  log_add(li, Eigen::ArrayXd::Constant(r.size(), mix.log_uniform), total, z, outlier);
  return total.sum();
}

struct EmOutcome {
  Model model;
  Eigen::ArrayXd z, r;  // posterior inlier probabilities and residuals at `model`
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
// The deformed model's starts run on at most this many points (then EM refines on all).
constexpr int kDeformedSearchPoints = 250;

template <int P>
EmOutcome run_em(const Model& start, const Cloud& x, const Mixture& mix, const Bounds& b, const FitOptions& o,
                 double sigma2 = 0.0) {
  const Eigen::Index n = x.rows();
  EmOutcome out;
  out.model = start;
  Radial rad;
  evaluate<P>(out.model, x, rad);
  out.z = Eigen::ArrayXd::Ones(n);
  // The first variance from all points equally: wide enough that the E-step keeps most of the cloud.
  // (or the caller's, when refining a solution found on a subset).
  out.sigma2 = std::max(sigma2 > 0.0 ? sigma2 : rad.r.square().sum() / (3.0 * double(n)), kSigma2Floor);
  double previous = std::numeric_limits<double>::infinity();
  Eigen::ArrayXd z(n);
  for (int it = 0; it < o.max_em_iterations; ++it) {
    e_step(mix, out.sigma2, rad.r, z);
    const double zsum = z.sum();
    if (!(zsum >= P)) break;  // fewer effective inliers than parameters: keep the last solution
    out.z = z;
    double cost = 0.0;
    out.lm_steps += levenberg_marquardt<P>(out.model, x, out.z, b, o.max_lm_iterations, rad, cost);
    out.em_iterations = it + 1;
    out.sigma2 = std::max(weighted_cost(rad, out.z) / (3.0 * zsum), kSigma2Floor);
    const double change = std::abs(previous - cost) / std::max(previous, 1e-300);
    previous = cost;
    // Stop at EMS's relative tolerance, or at an exact fit (RMS residual 1e-9 of the cloud's radius:
    // beyond it the relative change is rounding noise).
    if (cost / zsum < kExactCost || change < o.em_tolerance) break;
  }
  out.loglik = e_step(mix, out.sigma2, rad.r, out.z);
  out.r = std::move(rad.r);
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

void check_options(const FitOptions& o) {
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
}

// The cloud in the fit's own frame: centroid at the origin, principal axes as the frame, RMS radius 1.
struct NormalisedCloud {
  Eigen::Vector3d centroid;
  double scale = 1.0;
  Eigen::Matrix3d frame;  // columns: the principal axes, largest spread first, in input coordinates
  Eigen::Matrix3Xd x;     // the points in that frame and scale
};

// Every later choice depends on the points only through this frame, which moves with the cloud: frame
// and scale invariance. Refuses too few, non-finite, coincident, collinear and coplanar points by name.
NormalisedCloud normalise(const Eigen::Matrix3Xd& points) {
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
  NormalisedCloud c;
  c.centroid = points.rowwise().mean();
  const Eigen::Matrix3Xd centred = points.colwise() - c.centroid;
  c.scale = std::sqrt(centred.squaredNorm() / double(n));
  const double scale = c.scale;
  if (!(scale > 0.0) || scale <= 1e-12 * std::max(1.0, c.centroid.cwiseAbs().maxCoeff())) {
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
  Eigen::Matrix3d& frame = c.frame;
  frame.col(0) = eig.eigenvectors().col(2);
  frame.col(1) = eig.eigenvectors().col(1);
  for (int k = 0; k < 2; ++k) {
    const Eigen::RowVectorXd proj = frame.col(k).transpose() * centred / scale;
    if (proj.array().cube().sum() < 0.0) frame.col(k) = -frame.col(k);
  }
  frame.col(2) = frame.col(0).cross(frame.col(1));
  c.x = frame.transpose() * centred / scale;
  return c;
}

// The best undeformed solution found from the moment ellipsoid (and its 45-degree turns where two spreads
// are equal), then improved by switching; `steps` and `switches` count the work.
EmOutcome search_undeformed(const Eigen::Matrix3Xd& x, const Cloud& xs, const Mixture& mix, const Bounds& bounds,
                            const FitOptions& o, int& steps, int& switches) {
  const Eigen::Index n = x.cols();
  // Initial guess: an ellipsoid at the centroid along the principal axes; sqrt(3 var) is the semi-axis of
  // a sphere's surface sampled uniformly, and near it for other shapes.
  Model start;
  for (int k = 0; k < 3; ++k) {
    start.a[k] = std::clamp(std::sqrt(3.0 * x.row(k).squaredNorm() / double(n)), bounds.a_min, bounds.a_max);
  }
  EmOutcome best = run_em<kParams>(start, xs, mix, bounds, o);
  steps += best.lm_steps;
  // Two nearly equal principal spreads leave the frame's turn about the third axis undetermined (a square
  // box's cross-section has isotropic covariance), and a start 45 degrees off its faces converges to a
  // rounded, wrong solid. Such pairs also start from the frame turned 45 degrees about the third axis.
  for (int k = 0; k < 3; ++k) {
    const double si = x.row((k + 1) % 3).squaredNorm(), sj = x.row((k + 2) % 3).squaredNorm();
    if (std::min(si, sj) < kEqualSpreads * std::max(si, sj)) continue;
    Model turned = start;
    turned.r = Eigen::AngleAxisd(kPi / 4.0, Eigen::Vector3d::Unit(k)).toRotationMatrix();
    EmOutcome e = run_em<kParams>(turned, xs, mix, bounds, o);
    steps += e.lm_steps;
    if (e.loglik > best.loglik + 1e-6 * double(xs.rows())) best = std::move(e);
  }
  for (int round = 0; round < o.max_switches && best.sigma2 * 3.0 > kExactCost; ++round) {
    bool improved = false;
    EmOutcome round_best = best;
    for (const Model& c : switch_candidates(best.model, bounds)) {
      EmOutcome e = run_em<kParams>(c, xs, mix, bounds, o);
      steps += e.lm_steps;
      // A clear gain only (relative to the number of points): equal likelihoods are the same solid.
      if (e.loglik > round_best.loglik + 1e-6 * double(xs.rows())) {
        round_best = std::move(e);
        improved = true;
      }
    }
    if (!improved) break;
    best = std::move(round_best);
    ++switches;
  }
  return best;
}

// The deformed model's search from the undeformed solution `best` (bounds with taper/bend switched on).
// The deformations bend or taper the e1 axis (own z), which the undeformed solution may have put on any
// principal axis: the deformed model starts with z on each of its three axes (the cyclic permutations of
// switching), twice: from the undeformed solution, and from an ellipsoid with moment semi-axes in that
// frame (an undeformed fit to a strongly bent or tapered cloud is often a poor start: too long, too
// pointed). Every start has moment estimates of taper and bend, and begins with equal weights, so points
// the undeformed model called outliers (a banana's ends) count again. The likeliest wins. On 12 random
// noise-free clouds of each kind (bench_fit's shapes, deformed), the undeformed solution alone recovered
// all but 1, 1 and 3 of tapered, bent and both, these six starts all but 0, 1 and 1; on bench_fit's 20
// tapered clouds, all but 2 (four starts, without the solution's two axis moves: all but 3). They search
// a subset of at most kDeformedSearchPoints of the points (by the same hash, so still frame- and
// order-invariant; 500 found nothing more): each step costs 16 evaluations here.
EmOutcome search_deformed(const EmOutcome& best, const Eigen::Matrix3Xd& x, const Cloud& all, const Cloud& xs,
                          const Mixture& mix, const Bounds& bounds, const FitOptions& o, int& steps) {
  std::vector<Model> starts = switch_candidates(best.model, bounds);
  starts.back() = best.model;  // the two axis moves and the solution itself (not the 45-degree turn)
  const std::vector<Model> frames = starts;
  starts.insert(starts.end(), frames.begin(), frames.end());
  for (std::size_t i = 3; i < starts.size(); ++i) {
    Model& c = starts[i];
    c.e1 = c.e2 = 1.0;
    Eigen::ArrayXd px, py, pz;
    own_frame(c, xs, px, py, pz);
    c.a = Eigen::Vector3d(px.square().mean(), py.square().mean(), pz.square().mean()).cwiseSqrt() * std::sqrt(3.0);
    for (int k = 0; k < 3; ++k) c.a[k] = std::clamp(c.a[k], bounds.a_min, bounds.a_max);
  }
  for (Model& c : starts) estimate_deformation(c, xs, bounds);
  const int deformed_points =
      o.max_search_points > 0 ? std::min(o.max_search_points, kDeformedSearchPoints) : kDeformedSearchPoints;
  const std::vector<Eigen::Index> fewer = search_subset(x, deformed_points, o.seed);
  Cloud xd(Eigen::Index(fewer.size()), 3);
  for (std::size_t i = 0; i < fewer.size(); ++i) xd.row(Eigen::Index(i)) = all.row(fewer[i]);
  EmOutcome found;
  for (const Model& c : starts) {
    EmOutcome e = run_em<kDeformedParams>(c, xd, mix, bounds, o);
    steps += e.lm_steps;
    if (e.loglik > found.loglik) found = std::move(e);
  }
  return found;
}

// The solution back in the input frame and units, with the RMS residual of its inliers (z > 0.5).
FitResult to_input_frame(const EmOutcome& best, const NormalisedCloud& c, bool deformed, int steps, int switches) {
  const Model& m = best.model;
  const double scale = c.scale;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  Eigen::Quaterniond q(c.frame * m.r);
  pose.linear() = q.normalized().toRotationMatrix();
  pose.translation() = c.centroid + scale * (c.frame * m.t);
  Superquadric shape = Superquadric::with_axes(m.e1, m.e2, scale * m.a, pose);
  if (deformed) {
    // kx, ky are relative to a3 and alpha an angle in the own frame: only the curvature carries a unit.
    const detail::DeformationMap d = deformation_map(m);
    shape = shape.deformed({m.kx, m.ky, d.k / scale, d.k > 0.0 ? std::atan2(d.sa, d.ca) : 0.0});
  }
  FitResult result{shape, best.z.matrix(), 0.0, steps, best.em_iterations, switches, scale * std::sqrt(best.sigma2)};
  const Eigen::ArrayXd& r = best.r;
  double sum = 0.0;
  Eigen::Index count = 0;
  for (Eigen::Index i = 0; i < c.x.cols(); ++i) {
    if (best.z[i] > 0.5) {
      sum += r[i] * r[i];
      ++count;
    }
  }
  result.residual = count > 0 ? scale * std::sqrt(sum / double(count)) : std::numeric_limits<double>::quiet_NaN();
  return result;
}

}  // namespace

FitResult fit(const Eigen::Matrix3Xd& points, const FitOptions& o) {
  check_options(o);
  const NormalisedCloud cloud = normalise(points);
  const Eigen::Matrix3Xd& x = cloud.x;
  const Eigen::Index n = x.cols();

  Bounds bounds;
  bounds.e_min = o.min_exponent;
  Mixture mix{o.outlier_ratio, 0.0};
  const Eigen::Vector3d lo = x.rowwise().minCoeff(), hi = x.rowwise().maxCoeff();
  const double volume = std::max((hi - lo).prod(), 1e-300);
  mix.log_uniform = o.outlier_ratio > 0.0 ? std::log(o.outlier_ratio / volume) : 0.0;

  const std::vector<Eigen::Index> subset = search_subset(x, o.max_search_points, o.seed);
  const bool searched_all = Eigen::Index(subset.size()) == n;
  const Cloud all = x.transpose().array();
  Cloud xs(Eigen::Index(subset.size()), 3);
  for (std::size_t i = 0; i < subset.size(); ++i) xs.row(Eigen::Index(i)) = all.row(subset[i]);
  int total_steps = 0, switches = 0;
  EmOutcome best = search_undeformed(x, xs, mix, bounds, o, total_steps, switches);
  const bool deformed = o.taper || o.bend;
  if (deformed) {
    bounds.taper = o.taper;
    bounds.bend = o.bend;
    best = search_deformed(best, x, all, xs, mix, bounds, o, total_steps);
  }
  if (!searched_all || (deformed && x.cols() > kDeformedSearchPoints)) {
    // Refine on every point from the subset's solution and its noise level.
    const int em_subset = best.em_iterations;
    best = deformed ? run_em<kDeformedParams>(best.model, all, mix, bounds, o, best.sigma2)
                    : run_em<kParams>(best.model, all, mix, bounds, o, best.sigma2);
    total_steps += best.lm_steps;
    best.em_iterations += em_subset;
  }
  return to_input_frame(best, cloud, deformed, total_steps, switches);
}

}  // namespace sqgrasp
