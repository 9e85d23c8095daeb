// Fast exact epsilon: an expanding-polytope search (EPA) in 6-D, and the same machinery run to the end
// (quickhull: outside sets, farthest point first) from the polytope it left, when the whole hull is
// wanted for the volume.
//
// Why it is exact: every polytope vertex is a wrench, so the polytope P lies inside the hull H. The
// facet F nearest the origin is popped; when no wrench lies more than `tol` beyond F's plane, that
// plane supports H, so eps(H) <= d(F) + tol, and eps(H) >= eps(P) >= d(F) because every facet plane
// passes through its facet's vertices (checked) and F is the nearest. While the origin is still outside
// P, the same loop either swallows it or finds a supporting plane with the origin beyond it, which
// certifies "not force closure". Measured traps (dependencies.md "Fast epsilon"): tolerances below
// 1e-10 of the scale break on near-duplicate wrenches; each contact's pyramid wrenches are coplanar,
// which a positive visibility tolerance handles.
#include "quality_detail.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <utility>
#include <vector>

namespace sqgrasp {

using detail::Vec6;

struct FastQualityWorkspace::Impl {
  struct Facet {
    Vec6 n;                 // outward unit normal
    double d;               // n . x = d on the plane: the origin's signed distance (> 0: inner side)
    std::array<int, 6> v;   // wrench indices, increasing
    std::array<int, 6> nb;  // nb[s]: the facet across the ridge opposite v[s]
    int mark;               // visibility stamp of the current point insertion
    bool alive;
    // Whole hull only (quickhull's outside sets): the wrenches first found beyond this facet, as a
    // list threaded through Impl::next_outside, and the farthest of them.
    int outside = -1;
    int farthest = -1;
    double farthest_h = 0.0;
    double area = 0.0;  // the facet's 5-volume (whole hull only)
  };
  std::vector<Facet> facets;
  // Epsilon: (d, facet), a min-heap; whole hull: (farthest outside height, facet), a max-heap. Both
  // delete lazily (a dead facet is skipped when popped).
  std::vector<std::pair<double, int>> heap;
  std::vector<int> visible;
  struct Ridge {
    int slot;   // the slot of the outer facet that points at the visible facet
    int apex;   // the new point's slot in the new facet (its neighbour there is the outer facet)
    int facet;  // the new facet over this ridge (built in place at the end of the facet list)
  };
  std::vector<Ridge> horizon;
  std::vector<char> in_polytope;
  std::vector<int> next_outside;                      // per wrench: the next wrench in its facet's outside set
  std::vector<int> candidates;                        // the live facets a whole-hull run starts from
  Eigen::Matrix<double, Eigen::Dynamic, 6> wc;        // column-major copy: support queries are one GEMV
  Eigen::Matrix<double, Eigen::Dynamic, 6> residual;  // Gram-Schmidt scratch
  Eigen::VectorXd heights;
  // Open-addressing table matching the new facets' shared ridges (keyed by their 4 old vertices);
  // one entry per slot, so a probe touches one cache line.
  struct RidgeKey {
    std::uint64_t key;
    int facet, slot, stamp;
  };
  std::vector<RidgeKey> keys;
  int stamp = 0;
  Vec6 interior;
};

FastQualityWorkspace::FastQualityWorkspace() : impl_(std::make_unique<Impl>()) {}
FastQualityWorkspace::~FastQualityWorkspace() = default;
FastQualityWorkspace::FastQualityWorkspace(FastQualityWorkspace&&) noexcept = default;
FastQualityWorkspace& FastQualityWorkspace::operator=(FastQualityWorkspace&&) noexcept = default;

namespace {

using Impl = FastQualityWorkspace::Impl;
using Facet = Impl::Facet;
using Ridge = Impl::Ridge;
// Largest |sum of area * normal| / area a finished hull may have (valid hulls: ~1e-16..1e-13; folds
// measured here: 1e-10 and up, with volume errors of 1e-7..5 %).
constexpr double kBalanceTol = 1e-11;

enum class Outcome { Done, Flat, Anomaly };

// |det| of the 5x5 matrix a[0..4][0..4] (a sixth column is scratch), by Gaussian elimination with partial pivoting (the
// same arithmetic as Eigen's PartialPivLU, without its dynamic-block loops: one 6x6 LU per facet
// was ~17 % of the whole-hull time).
double abs_det5(double (&a)[5][6]) {
  double det = 1.0;
#pragma GCC unroll 5
  for (int k = 0; k < 5; ++k) {
    int piv = k;
    double best = std::abs(a[k][k]);
#pragma GCC unroll 4
    for (int i = k + 1; i < 5; ++i) {
      if (std::abs(a[i][k]) > best) {
        best = std::abs(a[i][k]);
        piv = i;
      }
    }
    if (best == 0.0) return 0.0;
    if (piv != k) {
#pragma GCC unroll 5
      for (int j = k; j < 5; ++j) std::swap(a[k][j], a[piv][j]);
    }
    const double inv = 1.0 / a[k][k];
    det *= a[k][k];
#pragma GCC unroll 4
    for (int i = k + 1; i < 5; ++i) {
      const double f = a[i][k] * inv;
#pragma GCC unroll 4
      for (int j = k + 1; j < 5; ++j) a[i][j] -= f * a[k][j];
    }
  }
  return std::abs(det);
}

struct Run {
  Outcome outcome = Outcome::Anomaly;
  int rank = -1;
  double epsilon = 0.0;  // signed: < 0 when the origin is outside
  Vec6 normal = Vec6::Zero();
  int facets = 0;
  double volume = 0.0;
  const char* why = "";  // what went wrong, for an anomaly
  double balance = 0.0;  // |sum of area * normal| / total area of the whole hull (0 when closed)
  double tol = 0.0;      // the visibility tolerance the run used
};

class Polytope {
 public:
  Polytope(Impl& ws, const Wrenches& w, double scale, double tol)
      : ws_(ws),
        w_(w),
        n_(static_cast<int>(w.rows())),
        tol_(tol),
        rank_tol_(1e-10 * scale),
        // Areas are carried from facet to facet by a ratio of two heights when both are at least this
        // (measured: volumes within 2e-14 of the vertex-computed ones on the paper's grasps), else
        // computed from the vertices.
        carry_height_(1e-3 * scale),
        // A plane through its facet's vertices is what the lower bound needs; the cheap normal update
        // is kept when its vertex residuals are this small, else the facet gets a QR of its own.
        res_tol_(1e-12 * scale) {}

  // Epsilon by the expanding polytope or, with `full`, the whole hull from the initial simplex.
  Run run(bool full) {
    Run r;
    r.tol = tol_;
    if (!initial_simplex(r, full)) return r.outcome == Outcome::Flat ? r : anomaly(r, why_);
    if (full) {
      const int simplex_facets = static_cast<int>(ws_.facets.size());
      ws_.candidates.resize(static_cast<std::size_t>(simplex_facets));
      for (int f = 0; f < simplex_facets; ++f) ws_.candidates[f] = f;
      return complete_from_candidates(r);
    }
    auto& heap = ws_.heap;
    while (!heap.empty()) {
      std::pop_heap(heap.begin(), heap.end(), std::greater<>());
      const int f = heap.back().second;
      heap.pop_back();
      if (!ws_.facets[f].alive) continue;
      int ip;
      const Facet& fc = ws_.facets[f];
      const double h = support(fc.n, ip);
      if (h - fc.d <= tol_) {
        r.outcome = Outcome::Done;
        r.epsilon = fc.d;
        r.normal = fc.n;
        r.facets = alive_;
        return r;
      }
      // A polytope vertex beyond a facet by more than tol: a reflex ridge left by rounding. This facet
      // cannot certify epsilon; the farthest wrench that is not a vertex yet can still expand it.
      if (ws_.in_polytope[ip] && support_outside(ip) - fc.d <= tol_) {
        return anomaly(r, "a polytope vertex lies beyond the nearest facet");
      }
      if (!add_point(ip, f, /*full=*/false)) return anomaly(r, why_);
    }
    return anomaly(r, "no facet left");
  }

  // The whole hull, continued from the polytope an epsilon run (at this tolerance) left in the
  // workspace: its vertices are hull vertices already, so that run's work is not redone, and epsilon
  // stays the epsilon run's whether or not the volume is asked for.
  Run complete() {
    Run r;
    r.tol = tol_;
    r.rank = 6;
    ws_.candidates.clear();
    for (int f = 0; f < static_cast<int>(ws_.facets.size()); ++f) {
      Facet& fc = ws_.facets[f];
      if (!fc.alive) continue;
      fc.outside = fc.farthest = -1;
      fc.farthest_h = 0.0;
      fc.area = facet_area(fc);  // the epsilon search leaves areas out
      ws_.candidates.push_back(f);
    }
    alive_ = static_cast<int>(ws_.candidates.size());
    return complete_from_candidates(r);
  }

 private:
  // Quickhull from the current polytope, whose live facets are ws_.candidates: every wrench not yet
  // inside waits in the outside set of one facet it lies beyond (by > tol); a facet whose set is
  // empty is final. Scanning only those sets, instead of every wrench against every popped facet, was
  // ~20 % of the whole-hull time.
  Run& complete_from_candidates(Run& r) {
    ws_.next_outside.assign(static_cast<std::size_t>(n_), -1);
    ws_.heap.clear();
    const auto& c = ws_.candidates;
    for (int i = 0; i < n_; ++i) {
      if (!ws_.in_polytope[i]) assign_outside(i, static_cast<int>(c.size()), [&](int k) { return c[k]; });
    }
    // The facet with the farthest outside wrench goes first: that order made ~10 % fewer facets
    // than last-in-first-out on the paper's grasps.
    for (int f : c) push_outside(f);
    while (!ws_.heap.empty()) {
      std::pop_heap(ws_.heap.begin(), ws_.heap.end());
      const int f = ws_.heap.back().second;
      ws_.heap.pop_back();
      if (!ws_.facets[f].alive) continue;
      if (!add_point(ws_.facets[f].farthest, f, /*full=*/true)) return anomaly(r, why_);
    }
    finish_full(r);
    return r;
  }

  Vec6 pt(int i) const { return w_.row(i).transpose(); }

  double support(const Vec6& dir, int& arg) {
    ws_.heights.noalias() = ws_.wc * dir;
    Eigen::Index i;
    const double h = ws_.heights.maxCoeff(&i);
    arg = static_cast<int>(i);
    return h;
  }

  // Puts wrench i in the outside set of the first facet facet_id(0..count-1) it lies beyond by more
  // than tol; a wrench beyond none of them is inside the hull for good (quickhull's argument: a point
  // outside the new hull that was beyond a removed facet lies beyond one of the new facets coned over
  // it).
  template <class FacetId>
  void assign_outside(int i, int count, FacetId facet_id) {
    const Vec6 x = pt(i);
    for (int k = 0; k < count; ++k) {
      Facet& fc = ws_.facets[facet_id(k)];
      const double h = fc.n.dot(x) - fc.d;
      if (h > tol_) {
        ws_.next_outside[i] = fc.outside;
        fc.outside = i;
        if (h > fc.farthest_h) {
          fc.farthest_h = h;
          fc.farthest = i;
        }
        return;
      }
    }
  }

  // After support(): the largest height among wrenches that are not polytope vertices (ip: its index).
  double support_outside(int& ip) const {
    double best = -std::numeric_limits<double>::infinity();
    for (int i = 0; i < n_; ++i) {
      if (!ws_.in_polytope[i] && ws_.heights[i] > best) {
        best = ws_.heights[i];
        ip = i;
      }
    }
    return best;
  }

  // Max-volume simplex by pivoted Gram-Schmidt; a residual below rank_tol_ means the set is flat.
  bool initial_simplex(Run& r, bool full) {
    ws_.wc = w_;
    ws_.heights.resize(n_);
    const Eigen::Matrix<double, 1, 6> mean = ws_.wc.colwise().mean();
    Eigen::Index i0;
    (ws_.wc.rowwise() - mean).rowwise().squaredNorm().maxCoeff(&i0);
    ws_.residual = ws_.wc.rowwise() - ws_.wc.row(i0);
    std::array<int, 7> s;
    s[0] = static_cast<int>(i0);
    for (int k = 1; k <= 6; ++k) {
      Eigen::Index j;
      const double best = ws_.residual.rowwise().squaredNorm().maxCoeff(&j);
      if (!(std::sqrt(best) > rank_tol_)) {
        r.outcome = Outcome::Flat;
        r.rank = k - 1;
        return false;
      }
      const Eigen::Matrix<double, 1, 6> q = ws_.residual.row(j) / std::sqrt(best);
      ws_.heights.noalias() = ws_.residual * q.transpose();
      ws_.residual.noalias() -= ws_.heights * q;
      s[k] = static_cast<int>(j);
    }
    r.rank = 6;
    // Every facet keeps its vertices in increasing order: the new facets' ridge keys then need no sort.
    std::sort(s.begin(), s.end());

    ws_.interior.setZero();
    for (int k = 0; k < 7; ++k) ws_.interior += pt(s[k]);
    ws_.interior /= 7.0;
    ws_.facets.clear();
    ws_.heap.clear();
    if (ws_.stamp > (1 << 29)) {  // stamps only need to differ between insertions: restart them
      ws_.stamp = 0;
      for (auto& k : ws_.keys) k.stamp = 0;
    }
    ws_.in_polytope.assign(static_cast<std::size_t>(n_), 0);
    for (int k = 0; k < 7; ++k) ws_.in_polytope[s[k]] = 1;
    // Facet a is opposite simplex vertex a; in it, the slot holding vertex b borders facet b.
    for (int a = 0; a < 7; ++a) {
      Facet f;
      int m = 0;
      for (int b = 0; b < 7; ++b) {
        if (b == a) continue;
        f.v[m] = s[b];
        f.nb[m] = b;
        ++m;
      }
      if (!plane_by_qr(f)) return fail("flat initial facet");
      if (full) f.area = facet_area(f);
      f.mark = 0;
      f.alive = true;
      push(f, full);
    }
    alive_ = 7;
    return true;
  }

  // The facet's 5-volume from its edges projected along the normal's largest axis c: the projection
  // scales 5-volumes by |n_c| >= 1/sqrt(6), so a 5x5 determinant does.
  double facet_area(const Facet& f) const {
    Eigen::Index c;
    f.n.cwiseAbs().maxCoeff(&c);
    double e[5][6];
    for (int k = 0; k < 5; ++k) {
      for (int j = 0; j < 6; ++j) e[k][j] = w_(f.v[k + 1], j) - w_(f.v[0], j);
      e[k][c] = e[k][5];  // a column swap leaves |det| as it is
    }
    return abs_det5(e) / (120.0 * std::abs(f.n[c]));
  }

  // QR plane through the facet's vertices, oriented away from the interior point.
  bool plane_by_qr(Facet& f) const {
    std::array<Vec6, 6> p;
    for (int k = 0; k < 6; ++k) p[k] = pt(f.v[k]);
    const double cond = detail::hyperplane_through(p, f.n, f.d);
    // The new facets' apexes stand >= tol above their ridges, so a flatter facet means broken input.
    if (!(cond > 1e-13)) return fail("flat facet");
    const double side = f.n.dot(ws_.interior) - f.d;
    if (side == 0.0) return fail("a facet through the interior point");
    if (side > 0.0) {
      f.n = -f.n;
      f.d = -f.d;
    }
    return true;
  }

  // The pending facets: a min-heap by distance for epsilon; the whole hull queues the facets that
  // have an outside set once the sets are filled (push_outside).
  void push(const Facet& f, bool full) {
    ws_.facets.push_back(f);
    if (full) return;
    ws_.heap.emplace_back(f.d, static_cast<int>(ws_.facets.size()) - 1);
    std::push_heap(ws_.heap.begin(), ws_.heap.end(), std::greater<>());
  }
  // Whole hull: a max-heap by the height of the facet's farthest outside wrench.
  void push_outside(int f) {
    if (ws_.facets[f].outside < 0) return;  // final
    ws_.heap.emplace_back(ws_.facets[f].farthest_h, f);
    std::push_heap(ws_.heap.begin(), ws_.heap.end());
  }

  // The facet over ridge (f, s) coned to p, with its plane. The new normal is orthogonal to the ridge,
  // so it lies in the plane of the two old normals sharing the ridge: a 2x2 problem instead of a QR
  // (which was 60 % of the time). Its vertex residuals decide whether that is accurate enough.
  // p_depth: p's distance below the outer facet's plane, or -1 when the plane needed its own QR.
  bool cone_facet(int f, int s, int ip, const Vec6& p, Facet& nf, int& apex, double& p_depth) const {
    const auto& F = ws_.facets;
    const int g = F[f].nb[s];
    // The ridge is f's vertices but v[s], still increasing; p goes where it keeps them so.
    int m = 0;
    apex = -1;
    for (int k = 0; k < 6; ++k) {
      if (k == s) continue;
      if (apex < 0 && ip < F[f].v[k]) apex = m++;
      nf.v[m++] = F[f].v[k];
    }
    if (apex < 0) apex = 5;
    nf.v[apex] = ip;
    nf.nb[apex] = g;
    nf.mark = 0;
    nf.alive = true;
    nf.outside = -1;
    nf.farthest = -1;
    nf.farthest_h = 0.0;
    const int r0 = nf.v[apex == 0 ? 1 : 0];
    const Vec6 a = p - pt(r0);
    const double alpha = F[f].n.dot(a);  // > tol: p is beyond f
    const double beta = F[g].n.dot(a);   // <= tol: p is not (far) beyond g
    nf.n = alpha * F[g].n - beta * F[f].n;
    const double len = nf.n.norm();
    bool ok = len > 1e-6 * (std::abs(alpha) + std::abs(beta));
    if (ok) {
      nf.n /= len;
      nf.d = nf.n.dot(p);
      for (int k = 0; k < 6 && ok; ++k) ok = k == apex || std::abs(nf.n.dot(pt(nf.v[k])) - nf.d) <= res_tol_;
      ok = ok && nf.n.dot(ws_.interior) < nf.d;
    }
    p_depth = ok ? -beta : -1.0;
    return ok || plane_by_qr(nf);
  }

  // Adds wrench ip, which lies beyond facet f0: removes the visible facets and cones the horizon.
  bool add_point(int ip, int f0, bool full) {
    auto& F = ws_.facets;
    const Vec6 p = pt(ip);
    ws_.stamp += 2;
    const int vis = ws_.stamp, invis = ws_.stamp + 1;
    ws_.horizon.clear();
    const int first_new = static_cast<int>(F.size());
    std::vector<int>& visible = ws_.visible;  // also the breadth-first queue
    visible.clear();
    visible.push_back(f0);
    F[f0].mark = vis;
    // Breadth-first over the visible facets from f0 (the visible region of a convex polytope is
    // connected). A facet counts as visible when p is more than tol beyond its plane, and also when
    // coning its ridge to p would leave it reflex: its far vertex more than tol above the new facet.
    // Without the second test, points within tol of a neighbour's plane leave reflex ridges whose
    // error grows with every insertion (3e-10, 4e-9, ... then a broken surface) on near-coplanar sets.
    for (std::size_t q = 0; q < visible.size(); ++q) {
      const int f = visible[q];
      for (int s = 0; s < 6; ++s) {
        const int g = F[f].nb[s];
        if (F[g].mark == vis) continue;
        if (F[g].mark != invis) {
          if (F[g].n.dot(p) - F[g].d > tol_) {
            F[g].mark = vis;
            visible.push_back(g);
            continue;
          }
          F[g].mark = invis;
        }
        // Built where it will stay (no copies); only indices are held across the push.
        F.emplace_back();
        Facet& nf = F.back();
        int apex;
        double p_depth;
        if (!cone_facet(f, s, ip, p, nf, apex, p_depth)) return false;
        int t = 0;
        while (t < 6 && F[g].nb[t] != f) ++t;
        if (t == 6) return fail("adjacency not symmetric");
        const double q_depth = nf.d - nf.n.dot(pt(F[g].v[t]));  // g's far vertex q below the new plane
        if (-q_depth > tol_) {
          F.pop_back();
          F[g].mark = vis;
          visible.push_back(g);
          continue;
        }
        // The new facet and g share the ridge: both areas are the ridge's 4-volume times a height over
        // it / 5, and those heights are p's depth below g and q's below the new facet, each divided by
        // the sine of the angle between the two normals. So the ratio of the depths carries g's area
        // over, where both are well above rounding.
        if (full) {
          nf.area =
              p_depth >= carry_height_ && q_depth >= carry_height_ ? F[g].area * (p_depth / q_depth) : facet_area(nf);
        }
        ws_.horizon.push_back({t, apex, static_cast<int>(F.size()) - 1});
      }
    }

    // Keep the new facets whose outer facet stayed invisible (the others cover ridges that are
    // interior now), packed from first_new on, and point the outer facets at them.
    int h = 0;
    for (Ridge& r : ws_.horizon) {
      const int g = F[r.facet].nb[r.apex];
      if (F[g].mark == vis) continue;
      const int id = first_new + h;
      if (r.facet != id) F[id] = F[r.facet];
      r.facet = id;
      F[g].nb[r.slot] = id;  // g's slot that pointed at the visible facet
      ws_.horizon[h++] = r;
    }
    F.resize(static_cast<std::size_t>(first_new + h));
    ws_.horizon.resize(static_cast<std::size_t>(h));

    // Link the new facets to each other: the ridge opposite v[k] (k >= 1) is p plus four old
    // vertices, shared by exactly two new facets.
    const int entries = 5 * h;
    int bits = 4;
    while ((1 << bits) < 2 * entries) ++bits;
    const std::size_t size = std::size_t(1) << bits;
    if (ws_.keys.size() < size) ws_.keys.resize(size, Impl::RidgeKey{0, 0, 0, 0});
    const std::uint64_t mask = size - 1;
    int links = 0;
    for (const Ridge& rd : ws_.horizon) {
      const int nf = rd.facet;
      const auto& v = F[nf].v;
      // The 3-faces shared with the other new facets: the ridge's five old vertices r less one. They
      // are in increasing order already, so packing them in order gives an exact key: the packed
      // prefix r[0..k-1] above the packed suffix r[k+1..4].
      std::uint64_t r[5];
#pragma GCC unroll 5
      for (int j = 0; j < 5; ++j) r[j] = std::uint64_t(v[j < rd.apex ? j : j + 1]);
      std::uint64_t suffix[5];
      suffix[4] = 0;
#pragma GCC unroll 4
      for (int k = 3; k >= 0; --k) suffix[k] = (r[k + 1] << (16 * (3 - k))) | suffix[k + 1];
      std::uint64_t prefix = 0;
#pragma GCC unroll 5
      for (int k = 0; k < 5; ++k) {
        const std::uint64_t key = k == 0 ? suffix[0] : (prefix << (16 * (4 - k))) | suffix[k];
        prefix = (prefix << 16) | r[k];
        const int vslot = k < rd.apex ? k : k + 1;  // the slot of r[k] in v
        std::uint64_t slot = ((key * 0x9E3779B97F4A7C15ull) >> (64 - bits)) & mask;
        while (true) {
          Impl::RidgeKey& entry = ws_.keys[slot];
          if (entry.stamp != vis) {
            entry = {key, nf, vslot, vis};
            break;
          }
          if (entry.key == key) {
            const int other = entry.facet;
            if (other < 0) return fail("a third facet on one ridge");
            F[nf].nb[vslot] = other;
            F[other].nb[entry.slot] = nf;
            entry.facet = -1;
            ++links;
            break;
          }
          slot = (slot + 1) & mask;
        }
      }
    }
    if (2 * links != entries) return fail("the horizon is not a closed 4-manifold");

    for (int f : ws_.visible) F[f].alive = false;
    alive_ += h - static_cast<int>(ws_.visible.size());
    ws_.in_polytope[ip] = 1;
    if (full) {
      for (int f : ws_.visible) {
        for (int q = F[f].outside; q >= 0;) {
          const int next = ws_.next_outside[q];
          if (q != ip) assign_outside(q, h, [first_new](int k) { return first_new + k; });
          q = next;
        }
      }
    }
    for (int e = 0; e < h; ++e) {
      const int id = first_new + e;
      if (full) {
        push_outside(id);
      } else {
        ws_.heap.emplace_back(F[id].d, id);
        std::push_heap(ws_.heap.begin(), ws_.heap.end(), std::greater<>());
      }
    }
    return true;
  }

  // Epsilon and volume of the finished hull. The volume adds the cones from the interior point over
  // every facet. Every facet supports the set and the surface is closed, but where many wrenches are
  // coplanar within tol it can still fold (two facets covering one patch), which would count that patch
  // twice. A closed, coherently oriented surface has sum(area * outward normal) = 0 (Minkowski), a fold
  // does not: that imbalance is the check.
  void finish_full(Run& r) {
    double nearest = std::numeric_limits<double>::infinity();
    double volume = 0.0, area = 0.0;
    Vec6 balance = Vec6::Zero();
    int count = 0;
    for (const Facet& f : ws_.facets) {
      if (!f.alive) continue;
      ++count;
      if (f.d < nearest) {
        nearest = f.d;
        r.normal = f.n;
      }
      const double a = f.area;
      const double cone = a * (f.d - f.n.dot(ws_.interior)) / 6.0;  // height * area / 6
      volume += cone;
      area += a;
      balance += a * f.n;
    }
    r.balance = balance.norm() / area;
    if (!(r.balance <= kBalanceTol)) {
      anomaly(r, "the hull surface folds (sum of area * normal is not 0)");
      return;
    }
    // Epsilon's upper bound needs the nearest plane to support every wrench; the outside sets imply
    // it, and one support query proves it.
    int arg;
    if (!(support(r.normal, arg) - nearest <= tol_)) {
      anomaly(r, "a wrench lies beyond the nearest facet");
      return;
    }
    r.outcome = Outcome::Done;
    r.epsilon = nearest;
    r.facets = count;
    r.volume = volume;
  }

  bool fail(const char* why) const {
    why_ = why;
    return false;
  }
  Run& anomaly(Run& r, const char* why) const {
    r.outcome = Outcome::Anomaly;
    r.why = why;
    return r;
  }

  Impl& ws_;
  const Wrenches& w_;
  const int n_;
  const double tol_, rank_tol_, carry_height_, res_tol_;
  int alive_ = 0;
  mutable const char* why_ = "";
};

}  // namespace

namespace {
// One method run with a rerun at a looser tolerance after an anomaly (the tolerance bounds the error,
// so it stays well below 1e-9 for wrench sets of scale ~1-3: 1e-10 and 3e-10 of the scale).
Run run_with_retry(Impl& ws, const Wrenches& w, double scale, bool full, int& retries) {
  Run r;
  for (const double rel : {1e-10, 3e-10}) {
    Polytope poly(ws, w, scale, rel * scale);
    r = poly.run(full);
    if (r.outcome != Outcome::Anomaly) return r;
    ++retries;
  }
  return r;
}
}  // namespace

namespace {
// Joggled copy of w: every coordinate moved by up to rel * scale, uniformly, from a fixed-seed
// splitmix64 stream, so the result is the same on every call and thread. Joggling puts the wrenches in
// general position: the flat patches' coplanar wrenches are what break the double hull (qhull's `QJ`,
// which GraspIt! runs, does the same). Each wrench moves by <= sqrt(6) rel scale, so the volume moves
// by at most that times the hull's surface area.
Wrenches joggled(const Wrenches& w, double rel, double scale) {
  std::uint64_t state = 0x5347524153500000ull;  // fixed seed
  auto next = [&state]() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  Wrenches out = w;
  for (Eigen::Index i = 0; i < out.rows(); ++i)
    for (Eigen::Index j = 0; j < 6; ++j) {
      const double u = static_cast<double>(next() >> 11) * 0x1.0p-53;  // [0, 1)
      out(i, j) += (2.0 * u - 1.0) * rel * scale;
    }
  return out;
}

QualityResult fast_quality_impl(const Wrenches& w, bool compute_volume, FastQualityWorkspace& workspace,
                                int exact_fallback_wrenches) {
  detail::require_finite(w);
  QualityResult out;
  out.method = QualityMethod::Fast;
  if (w.rows() == 0) return out;
  const double scale = detail::wrench_scale(w);
  if (!(scale > 0.0)) {
    out.rank = 0;  // every wrench is zero
    return out;
  }
  if (w.rows() > 65535) return hull_quality(w);  // beyond the 16-bit ridge keys

  // Epsilon from the expanding polytope even when the whole hull is built: its stopping facet is
  // certified to support the set, and epsilon then does not depend on compute_volume.
  const Run e = run_with_retry(workspace.impl(), w, scale, /*full=*/false, out.retries);
  if (e.outcome == Outcome::Anomaly) {
    // Still broken: the exact reference decides. Never a wrong number.
    QualityResult exact = hull_quality(w);
    exact.retries = out.retries;
    if (!compute_volume) exact.volume = 0.0;
    return exact;
  }
  out.rank = e.rank;
  if (e.outcome == Outcome::Flat) return out;
  out.epsilon = std::max(0.0, e.epsilon);
  out.num_facets = e.facets;
  out.force_closure = out.epsilon > force_closure_tolerance(scale);
  if (out.force_closure) out.worst_wrench = e.normal;
  if (!compute_volume) return out;

  // The volume: the whole hull, grown on from the expanding polytope; after an anomaly, from scratch
  // (with its own retry), then from the exact reference.
  // A large set (a flat patch's many corners) that breaks the hull grown from the polytope is
  // coplanar enough to break it from scratch too: it goes straight to the joggled hull. (On the
  // paper's grasps the from-scratch retries only ever ran, and helped, on at most 7 contacts.)
  const bool large = exact_fallback_wrenches >= 0 && w.rows() > exact_fallback_wrenches;
  Run v = Polytope(workspace.impl(), w, scale, e.tol).complete();
  if (v.outcome == Outcome::Anomaly) {
    ++out.retries;
    if (!large) v = run_with_retry(workspace.impl(), w, scale, /*full=*/true, out.retries);
  }
  if (v.outcome == Outcome::Done) {
    out.volume = v.volume;
    out.num_facets = v.facets;
    return out;
  }
  if (large) {
    // CGAL's exact hull costs 0.1-1.6 s on such sets, the joggled double hull 5-30 ms. The scale
    // grows by at most sqrt(6) rel, which no tolerance notices.
    for (const double rel : {1e-7, 1e-6}) {
      const Wrenches j = joggled(w, rel, scale);
      const Run jv = run_with_retry(workspace.impl(), j, detail::wrench_scale(j), /*full=*/true, out.retries);
      if (jv.outcome == Outcome::Done) {
        out.volume = jv.volume;
        out.num_facets = jv.facets;
        out.volume_joggle = rel;
        return out;
      }
    }
  }
  const QualityResult exact = hull_quality(w);
  out.volume = exact.volume;
  out.num_facets = exact.num_facets;
  out.method = QualityMethod::Hull;
  return out;
}

FastQualityWorkspace& thread_workspace() {
  thread_local FastQualityWorkspace workspace;
  return workspace;
}
}  // namespace

QualityResult fast_quality(const Wrenches& w, bool compute_volume, FastQualityWorkspace& workspace) {
  return fast_quality_impl(w, compute_volume, workspace, -1);
}

QualityResult fast_quality(const Wrenches& w, bool compute_volume) {
  return fast_quality_impl(w, compute_volume, thread_workspace(), -1);
}

QualityResult detail::fast_quality_bounded(const Wrenches& w, bool compute_volume, int exact_fallback_wrenches) {
  return fast_quality_impl(w, compute_volume, thread_workspace(), exact_fallback_wrenches);
}

}  // namespace sqgrasp
