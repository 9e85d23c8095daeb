// Fuzz smoke run through the C++ API (issue 10): random grasps, many of them invalid or extreme, on
// random superquadrics and random bumpy meshes, plus broken meshes. Run under the sanitizer build:
//   sqgrasp_fuzz_smoke [grasps=10000] [seed=1]
// Exit status 0 only if every result is sane; any sanitizer report aborts the run.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <stdexcept>
#include <vector>

#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;

TriangleMesh bumpy(std::mt19937_64& rng, const TriangleMesh& base) {
  std::uniform_real_distribution<double> U(0.85, 1.15);
  TriangleMesh m = base;
  // Radial bumps keep the mesh closed and star-shaped (so still outward) but non-convex.
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i) m.vertices.row(i) *= U(rng);
  return m;
}

double weird(std::mt19937_64& rng, double typical) {
  std::uniform_int_distribution<int> pick(0, 19);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  switch (pick(rng)) {
    case 0:
      return std::numeric_limits<double>::quiet_NaN();
    case 1:
      return std::numeric_limits<double>::infinity();
    case 2:
      return 1e300;
    case 3:
      return -1e-300;
    case 4:
      return 0.0;
    default:
      return typical * U(rng);
  }
}
}  // namespace

int main(int argc, char** argv) {
  const long n = argc > 1 ? std::atol(argv[1]) : 10000;
  const unsigned long seed = argc > 2 ? std::strtoul(argv[2], nullptr, 10) : 1;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  auto hand = std::make_shared<const HandModel>(HandModel::barrett());
  long tested = 0, ok = 0, invalid = 0, bad = 0, meshes_rejected = 0;

  // Meshes that cannot be a surface must be refused with invalid_argument; any other mesh (open,
  // inside out, with a degenerate face) is an object. Never a crash.
  for (int k = 0; k < 60; ++k) {
    TriangleMesh m = Superquadric(0.2 + 1.8 * U(rng), 0.2 + 1.8 * U(rng)).mesh(4 + k % 10);
    const bool refuse = k % 6 == 2 || k % 6 == 3 || k % 6 == 5;
    switch (k % 6) {
      case 0:
        m.faces.conservativeResize(m.faces.rows() - 1, 3);
        break;  // open
      case 1:
        m.faces(0, 1) = m.faces(0, 0);
        break;  // degenerate
      case 2:
        m.vertices(0, 0) = std::nan("");
        break;  // NaN
      case 3:
        m.faces(0, 2) = static_cast<int>(m.vertices.rows()) + 5;
        break;  // bad index
      case 4:
        m.faces.col(1).swap(m.faces.col(2));
        break;  // inside out
      case 5:
        m.faces.col(1) = m.faces.col(0);
        break;  // every face degenerate
    }
    try {
      GraspObject o(m, Material::Metal);
      if (refuse) {
        std::printf("mesh %d that cannot be a surface accepted\n", k);
        ++bad;
      }
    } catch (const std::invalid_argument&) {
      ++meshes_rejected;
      if (!refuse) {
        std::printf("usable mesh %d refused\n", k);
        ++bad;
      }
    }
  }

  while (tested < n) {
    const double e1 = 0.05 + 1.95 * U(rng), e2 = 0.05 + 1.95 * U(rng);
    const Superquadric sq(e1, e2, Eigen::Vector3d(0.3 + U(rng), 0.3 + U(rng), 0.3 + U(rng)), 60.0 + 240.0 * U(rng));
    TriangleMesh mesh = sq.mesh(6 + static_cast<int>(30 * U(rng)));
    if (U(rng) < 0.25) mesh = bumpy(rng, mesh);
    if (U(rng) < 0.15) mesh.faces.conservativeResize(mesh.faces.rows() * 3 / 4, 3);  // open: a quarter missing
    std::shared_ptr<GraspObject> object;
    try {
      object = std::make_shared<GraspObject>(mesh, static_cast<Material>(static_cast<int>(7 * U(rng)) % 7));
    } catch (const std::invalid_argument&) {
      continue;  // e.g. slivers at tiny e; refusing them is the contract
    }
    GraspTester tester(hand, object);
    std::vector<GraspRequest> req;
    for (int i = 0; i < 100; ++i) {
      const double eta = (U(rng) - 0.5) * kPi, omega = (2 * U(rng) - 1) * kPi;
      GraspRequest r{sq.surface_point(eta, omega), sq.normal(eta, omega), 2 * kPi * U(rng), kPi / 2 * U(rng)};
      if (U(rng) < 0.1) r.point[static_cast<int>(3 * U(rng)) % 3] = weird(rng, 500.0);
      if (U(rng) < 0.05) r.normal = Eigen::Vector3d(weird(rng, 1.0), weird(rng, 1.0), weird(rng, 1.0));
      if (U(rng) < 0.05) r.roll = weird(rng, 100.0);
      if (U(rng) < 0.05) r.spread = weird(rng, 10.0);
      if (U(rng) < 0.05) r.point *= 0.2;  // start inside the object
      req.push_back(r);
    }
    const auto results = tester.test_many(req, 2);
    for (size_t i = 0; i < results.size(); ++i) {
      const GraspResult& r = results[i];
      ++tested;
      if (r.status == GraspStatus::InvalidInput) {
        ++invalid;
        continue;
      }
      const bool finite = std::isfinite(r.quality) && std::isfinite(r.volume) && r.joints.allFinite() &&
                          r.dofs.allFinite() && r.palm_pose.matrix().allFinite();
      bool sane = finite && r.quality >= 0.0 && r.volume >= 0.0;
      for (int j = 0; j < hand->num_joints() && sane; ++j)
        sane = r.joints[j] >= hand->joints()[j].min - 1e-9 && r.joints[j] <= hand->joints()[j].max + 1e-9;
      for (const Contact& c : r.contacts) sane = sane && c.position.allFinite() && std::abs(c.normal.norm() - 1) < 1e-6;
      if (r.status == GraspStatus::Ok) ++ok;
      if (!sane) {
        ++bad;
        std::printf("insane result: status %s quality %g\n", status_name(r.status), r.quality);
      }
    }
  }
  std::printf("fuzz smoke: %ld grasps (%ld ok, %ld invalid input), %ld broken meshes rejected, %ld bad results\n",
              tested, ok, invalid, meshes_rejected, bad);
  return bad == 0 ? 0 : 1;
}
