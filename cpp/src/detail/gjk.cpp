#include "detail/gjk.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace sqgrasp::detail {

namespace {

using V3 = Eigen::Vector3d;

// The closest point of a sub-simplex to the origin: which input points carry it (in input order, so
// the newest point stays last), their barycentric weights, the point and its squared norm.
struct Sub {
  int n = 0;
  int idx[4] = {0, 0, 0, 0};
  double lam[4] = {0, 0, 0, 0};
  V3 v = V3::Zero();
  double vv = std::numeric_limits<double>::infinity();
};

inline bool same_sign(double a, double b) { return (a > 0.0 && b > 0.0) || (a < 0.0 && b < 0.0); }

inline Sub single(const V3* w, int i) {
  Sub s;
  s.n = 1;
  s.idx[0] = i;
  s.lam[0] = 1.0;
  s.v = w[i];
  s.vv = w[i].squaredNorm();
  return s;
}

inline void keep_best(Sub& best, const Sub& s) {
  if (s.vv < best.vv) best = s;
}

// Segment w[i0] w[i1] (w[i1] the newer point).
Sub s1d(const V3* w, int i0, int i1) {
  const V3 t = w[i1] - w[i0];
  const double tt = t.squaredNorm();
  if (!(tt > 0.0)) return single(w, i1);
  const double l = -w[i0].dot(t) / tt;
  if (l <= 0.0) return single(w, i0);
  if (l >= 1.0) return single(w, i1);
  Sub s;
  s.n = 2;
  s.idx[0] = i0;
  s.idx[1] = i1;
  s.lam[0] = 1.0 - l;
  s.lam[1] = l;
  s.v = s.lam[0] * w[i0] + l * w[i1];
  s.vv = s.v.squaredNorm();
  return s;
}

// Triangle: project the origin onto its plane, then compare the signs of the sub-triangle areas with
// the origin's projection in place of each vertex, in the coordinate plane where the triangle's
// projected area is largest (signed volumes). Inside: the projection; otherwise the best of the
// edges the projection lies beyond.
Sub s2d(const V3* w, int i0, int i1, int i2, bool newest_only) {
  const V3& a = w[i0];
  const V3& b = w[i1];
  const V3& c = w[i2];
  const V3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  Sub best;
  if (nn > 0.0 && std::isfinite(nn)) {
    int k;
    n.cwiseAbs().maxCoeff(&k);
    const int x = (k + 1) % 3, y = (k + 2) % 3;
    const V3 p = (a.dot(n) / nn) * n;
    auto cross2 = [&](const V3& u, const V3& v) { return u[x] * v[y] - u[y] * v[x]; };
    const V3 pa = a - p, pb = b - p, pc = c - p;
    const double c0 = cross2(pb, pc), c1 = cross2(pc, pa), c2 = cross2(pa, pb);
    const double mu = n[k];
    const bool s0 = same_sign(mu, c0), s1 = same_sign(mu, c1), s2 = same_sign(mu, c2);
    if (s0 && s1 && s2) {
      const double sum = c0 + c1 + c2;
      Sub s;
      s.n = 3;
      s.idx[0] = i0;
      s.idx[1] = i1;
      s.idx[2] = i2;
      s.lam[0] = c0 / sum;
      s.lam[1] = c1 / sum;
      s.lam[2] = c2 / sum;
      s.v = s.lam[0] * a + s.lam[1] * b + s.lam[2] * c;
      s.vv = s.v.squaredNorm();
      return s;
    }
    // Only the edges with the newest point (i2): a closest point on the old edge would be no closer
    // than the last iterate, and the caller then stops with the old simplex.
    if (!s0) keep_best(best, s1d(w, i1, i2));
    if (!s1) keep_best(best, s1d(w, i0, i2));
    if (!s2 && !newest_only) keep_best(best, s1d(w, i0, i1));
    if (best.n == 0) best = single(w, i2);
    return best;
  }
  // Degenerate (collinear or repeated points): the best edge.
  keep_best(best, s1d(w, i1, i2));
  keep_best(best, s1d(w, i0, i2));
  keep_best(best, s1d(w, i0, i1));
  return best;
}

// Tetrahedron w[0..3]: the barycentric weights of the origin are the signed volumes with the origin
// in place of each vertex over the whole volume. All of one sign: the origin is inside (overlap).
// Otherwise the best of the faces it lies beyond.
Sub s3d(const V3* w) {
  auto det3 = [](const V3& a, const V3& b, const V3& c) { return a.dot(b.cross(c)); };
  const double c0 = det3(w[1], w[2], w[3]);
  const double c1 = -det3(w[0], w[2], w[3]);
  const double c2 = det3(w[0], w[1], w[3]);
  const double c3 = -det3(w[0], w[1], w[2]);
  const double vol = det3(w[1] - w[0], w[2] - w[0], w[3] - w[0]);
  const bool s0 = same_sign(vol, c0), s1 = same_sign(vol, c1), s2 = same_sign(vol, c2), s3 = same_sign(vol, c3);
  if (s0 && s1 && s2 && s3) {
    const double sum = c0 + c1 + c2 + c3;
    Sub s;
    s.n = 4;
    for (int k = 0; k < 4; ++k) s.idx[k] = k;
    s.lam[0] = c0 / sum;
    s.lam[1] = c1 / sum;
    s.lam[2] = c2 / sum;
    s.lam[3] = c3 / sum;
    s.v.setZero();
    s.vv = 0.0;
    return s;
  }
  Sub best;
  // Only the faces with the newest point w[3] (see s2d); inside them, only its edges too.
  if (!s0) keep_best(best, s2d(w, 1, 2, 3, true));
  if (!s1) keep_best(best, s2d(w, 0, 2, 3, true));
  if (!s2) keep_best(best, s2d(w, 0, 1, 3, true));
  if (best.n == 0) best = single(w, 3);
  return best;
}

// The simplex a run stopped on, to start a later run between the same sets there.
inline void keep_simplex(GjkResult& r, int n, const int* ia, const int* ib) {
  if (n > 3) return;
  r.simplex.n = n;
  for (int k = 0; k < n; ++k) {
    r.simplex.a[k] = ia[k];
    r.simplex.b[k] = ib[k];
  }
}

constexpr int kMaxIterations = 128;
constexpr double kRelative = 1e-13;  // stop when |v|^2 - v.w <= kRelative |v|^2: relative error <= 1e-13
constexpr double kTouch = 1e-13;     // |v| below kTouch times the largest |w|: touching (distance 0)

}  // namespace

GjkResult gjk_distance(const PointSet& a, const PointSet& b, int ia0, int ib0, double cutoff) {
  return gjk_distance(a, b, GjkSimplex{}, ia0, ib0, cutoff);
}

GjkResult gjk_distance(const PointSet& a, const PointSet& b, const GjkSimplex& start, int ia0, int ib0, double cutoff) {
  V3 w[4];
  int ia[4], ib[4];
  double lam[4];
  int n = 1;
  // A one-point simplex is just a starting pair; longer ones are taken up below.
  ia[0] = start.n == 1 ? start.a[0] : ia0;
  ib[0] = start.n == 1 ? start.b[0] : ib0;
  w[0] = a.point(ia[0]) - b.point(ib[0]);
  lam[0] = 1.0;
  V3 v = w[0];
  double vv = v.squaredNorm();
  double wmax2 = vv;
  // Keep the sub-simplex s of the current points, compacted in place: it lists its points in input
  // order (idx[k] >= k, increasing), so copying forward never overwrites a point still to be read.
  auto adopt = [&](const Sub& s) {
    for (int k = 0; k < s.n; ++k) {
      const int j = s.idx[k];
      if (j != k) {
        w[k] = w[j];
        ia[k] = ia[j];
        ib[k] = ib[j];
      }
      lam[k] = s.lam[k];
    }
    n = s.n;
    v = s.v;
    vv = s.vv;
  };
  if (start.n >= 2) {
    // The closest point of the old simplex at the new positions (all its faces and edges: none of its
    // points is newer than the others), then the usual iterations from there.
    n = start.n;
    for (int k = 0; k < n; ++k) {
      ia[k] = start.a[k];
      ib[k] = start.b[k];
      w[k] = a.point(ia[k]) - b.point(ib[k]);
      wmax2 = std::max(wmax2, w[k].squaredNorm());
    }
    adopt(n == 2 ? s1d(w, 0, 1) : s2d(w, 0, 1, 2, false));
  }
  const double cut2 = cutoff * cutoff;
  GjkResult r;
  for (int it = 0; it < kMaxIterations; ++it) {
    r.iterations = it + 1;
    if (vv <= kTouch * kTouch * wmax2) {
      r.overlap = true;
      break;
    }
    const int sa = a.support(-v), sb = b.support(v);
    const V3 p = a.point(sa) - b.point(sb);
    const double vw = v.dot(p);
    if (vw > 0.0 && vw * vw >= cut2 * vv) {  // the plane normal to v through p separates by >= cutoff
      r.cut = true;
      r.distance = vw / std::sqrt(vv);
      r.v = v;
      keep_simplex(r, n, ia, ib);
      return r;
    }
    if (vv - vw <= kRelative * vv) break;
    bool known = false;
    for (int k = 0; k < n; ++k) known = known || (ia[k] == sa && ib[k] == sb);
    if (known) break;
    w[n] = p;
    ia[n] = sa;
    ib[n] = sb;
    ++n;
    wmax2 = std::max(wmax2, p.squaredNorm());
    const Sub s = n == 2 ? s1d(w, 0, 1) : n == 3 ? s2d(w, 0, 1, 2, true) : s3d(w);
    if (s.n == 4) {
      for (int k = 0; k < 4; ++k) lam[k] = s.lam[k];
      v.setZero();
      vv = 0.0;
      r.overlap = true;
      break;
    }
    if (!(s.vv < vv)) {  // no progress (rounding): keep the simplex before this point
      --n;
      break;
    }
    adopt(s);
  }
  r.pa.setZero();
  r.pb.setZero();
  for (int k = 0; k < n; ++k) {
    r.pa += lam[k] * a.point(ia[k]);
    r.pb += lam[k] * b.point(ib[k]);
  }
  r.ia = ia[n - 1];
  r.ib = ib[n - 1];
  r.distance = r.overlap ? 0.0 : std::sqrt(vv);
  r.v = v;
  if (!r.overlap) keep_simplex(r, n, ia, ib);
  return r;
}

}  // namespace sqgrasp::detail
