// Grasp quality: contact wrenches, the L1 epsilon and volume (fast and hull), and a batch call that times
// each evaluation inside C++ (for benchmarks/bench_epsilon.py: Python overhead would dominate 10 us calls).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.hpp"
#include "sqgrasp/quality.hpp"
#include "sqgrasp/wrench_space.hpp"

#include <chrono>
#include <string>
#include <thread>
#include <vector>

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;

namespace {

Contacts to_contacts(const DoubleArray& points, const DoubleArray& normals, const DoubleArray& mu) {
  require_shape(points, "points", 3);
  require_shape(normals, "normals", 3);
  require_shape(mu, "friction", -1);
  const py::ssize_t n = points.shape(0);
  if (normals.shape(0) != n || mu.shape(0) != n) {
    throw py::value_error("points, normals and friction must have the same length, got " + std::to_string(n) + ", " +
                          std::to_string(normals.shape(0)) + " and " + std::to_string(mu.shape(0)));
  }
  auto p = points.unchecked<2>();
  auto q = normals.unchecked<2>();
  auto m = mu.unchecked<1>();
  Contacts c(static_cast<std::size_t>(n));
  for (py::ssize_t i = 0; i < n; ++i) {
    c[i].position = {p(i, 0), p(i, 1), p(i, 2)};
    c[i].normal = {q(i, 0), q(i, 1), q(i, 2)};
    c[i].mu = m(i);
  }
  return c;
}

Wrenches to_wrenches(const DoubleArray& w, const char* name) {
  if (w.ndim() == 2 && w.shape(0) == 0) return Wrenches(0, 6);
  require_shape(w, name, 6);
  Wrenches out(w.shape(0), 6);
  std::copy(w.data(), w.data() + w.size(), out.data());
  return out;
}

QualityOptions options_for(QualityMethod method, bool compute_volume, int cone_edges) {
  QualityOptions o;
  o.method = method;
  o.compute_volume = compute_volume;
  o.cone_edges = cone_edges;
  return o;
}

}  // namespace

void expose_quality(py::module_& m) {
  py::enum_<QualityMethod>(m, "QualityMethod", "How epsilon and the volume are computed.")
      .value("Fast", QualityMethod::Fast, "expanding polytope (epsilon) / double beneath-beyond hull (volume)")
      .value("Hull", QualityMethod::Hull, "CGAL 6-D triangulation with verified facet planes (the reference)");

  py::class_<QualityResult>(m, "QualityResult", "Ferrari-Canny L1 quality of one wrench set.")
      .def_readonly("epsilon", &QualityResult::epsilon)
      .def_readonly("volume", &QualityResult::volume)
      .def_readonly("worst_wrench", &QualityResult::worst_wrench)
      .def_readonly("num_facets", &QualityResult::num_facets)
      .def_readonly("force_closure", &QualityResult::force_closure)
      .def_readonly("rank", &QualityResult::rank)
      .def_readonly("method", &QualityResult::method)
      .def_readonly("retries", &QualityResult::retries)
      .def_readonly("volume_contacts", &QualityResult::volume_contacts)
      .def_readonly("volume_joggle", &QualityResult::volume_joggle)
      .def("__repr__", [](const QualityResult& r) {
        return "QualityResult(epsilon=" + std::to_string(r.epsilon) + ", volume=" + std::to_string(r.volume) +
               ", force_closure=" + (r.force_closure ? "True" : "False") + ", rank=" + std::to_string(r.rank) +
               ", num_facets=" + std::to_string(r.num_facets) + ")";
      });

  m.def("force_closure_tolerance", &force_closure_tolerance, py::arg("scale"),
        "Force-closure threshold on epsilon for a wrench set whose largest wrench norm is `scale`.");

  m.def(
      "contact_wrenches",
      [](const DoubleArray& points, const DoubleArray& normals, const DoubleArray& mu, const Eigen::Vector3d& center,
         double torque_scale, int cone_edges) {
        const Contacts c = to_contacts(points, normals, mu);
        Wrenches w;
        {
          py::gil_scoped_release release;
          w = contact_wrenches(c, center, torque_scale, cone_edges);
        }
        return w;
      },
      py::arg("points"), py::arg("normals"), py::arg("friction"), py::arg("center"), py::arg("torque_scale"),
      py::arg("cone_edges") = 8,
      "Friction-pyramid wrenches [f, (p - c) x f / R], cone_edges per contact (1 per frictionless one).");

  m.def(
      "wrench_space_quality",
      [](const DoubleArray& wrenches, QualityMethod method, bool compute_volume) {
        const Wrenches w = to_wrenches(wrenches, "wrenches");
        py::gil_scoped_release release;
        return wrench_space_quality(w, options_for(method, compute_volume, 8));
      },
      py::arg("wrenches"), py::arg("method") = QualityMethod::Fast, py::arg("compute_volume") = true,
      "Epsilon, volume, worst wrench and force closure of the convex hull of (N, 6) wrenches.");

  m.def(
      "grasp_quality",
      [](const DoubleArray& points, const DoubleArray& normals, const DoubleArray& mu, const Eigen::Vector3d& center,
         double torque_scale, int cone_edges, QualityMethod method, bool compute_volume, const std::vector<int>& links,
         int volume_max_contacts, int volume_exact_fallback_wrenches) {
        Contacts c = to_contacts(points, normals, mu);
        if (!links.empty()) {
          if (links.size() != c.size())
            throw py::value_error("links must have one entry per contact (" + std::to_string(c.size()) + "), got " +
                                  std::to_string(links.size()));
          for (std::size_t i = 0; i < c.size(); ++i) c[i].link = links[i];
        }
        QualityOptions o = options_for(method, compute_volume, cone_edges);
        o.volume_max_contacts = volume_max_contacts;
        o.volume_exact_fallback_wrenches = volume_exact_fallback_wrenches;
        py::gil_scoped_release release;
        return grasp_quality(c, center, torque_scale, o);
      },
      py::arg("points"), py::arg("normals"), py::arg("friction"), py::arg("center"), py::arg("torque_scale"),
      py::arg("cone_edges") = 8, py::arg("method") = QualityMethod::Fast, py::arg("compute_volume") = true,
      py::arg("links") = std::vector<int>{}, py::arg("volume_max_contacts") = QualityOptions{}.volume_max_contacts,
      py::arg("volume_exact_fallback_wrenches") = QualityOptions{}.volume_exact_fallback_wrenches,
      "The grasp tester's entry point: contact wrenches and their L1 quality, the volume's cost bounded\n"
      "(QualityOptions in quality.hpp): `links` (hand link per contact) groups the flat patches that\n"
      "volume_max_contacts thins.");

  m.def(
      "quality_batch",
      [](const std::vector<DoubleArray>& sets, QualityMethod method, bool compute_volume, int repeats, int threads) {
        if (repeats < 1)
          throw py::value_error("repeats = " + std::to_string(repeats) + " is out of range: allowed repeats >= 1");
        if (threads < 1)
          throw py::value_error("threads = " + std::to_string(threads) + " is out of range: allowed threads >= 1");
        std::vector<Wrenches> ws;
        ws.reserve(sets.size());
        for (std::size_t i = 0; i < sets.size(); ++i)
          ws.push_back(to_wrenches(sets[i], ("sets[" + std::to_string(i) + "]").c_str()));
        const py::ssize_t n = static_cast<py::ssize_t>(ws.size());
        DoubleArray eps(n), vol(n), seconds({py::ssize_t(repeats), n});
        py::array_t<bool> fc(n);
        py::array_t<int> used(n), retries(n);
        {
          // Raw pointers: the arrays are ours and the GIL is released, so no numpy calls below.
          double* e = eps.mutable_data();
          double* v = vol.mutable_data();
          double* t = seconds.mutable_data();
          bool* f = fc.mutable_data();
          int* u = used.mutable_data();
          int* r = retries.mutable_data();
          py::gil_scoped_release release;
          // Thread k takes sets k, k + threads, ...; each has its own workspace (no shared state).
          auto work = [&](int k) {
            FastQualityWorkspace workspace;
            for (int rep = 0; rep < repeats; ++rep) {
              for (py::ssize_t i = k; i < n; i += threads) {
                const auto t0 = std::chrono::steady_clock::now();
                const QualityResult q = method == QualityMethod::Fast ? fast_quality(ws[i], compute_volume, workspace)
                                                                      : hull_quality(ws[i]);
                const auto t1 = std::chrono::steady_clock::now();
                t[rep * n + i] = std::chrono::duration<double>(t1 - t0).count();
                e[i] = q.epsilon;
                v[i] = compute_volume ? q.volume : 0.0;
                f[i] = q.force_closure;
                u[i] = static_cast<int>(q.method);
                r[i] = q.retries;
              }
            }
          };
          std::vector<std::thread> pool;
          for (int k = 1; k < threads; ++k) pool.emplace_back(work, k);
          work(0);
          for (std::thread& th : pool) th.join();
        }
        py::dict out;
        out["epsilon"] = eps;
        out["volume"] = vol;
        out["force_closure"] = fc;
        out["seconds"] = seconds;
        out["method"] = used;
        out["retries"] = retries;
        return out;
      },
      py::arg("sets"), py::arg("method") = QualityMethod::Fast, py::arg("compute_volume") = false,
      py::arg("repeats") = 1, py::arg("threads") = 1,
      "Quality of many (N_i, 6) wrench sets in one call, GIL released, each evaluation timed in C++ with\n"
      "std::chrono::steady_clock (use threads=1 for timings). Returns a dict of arrays: epsilon, volume,\n"
      "force_closure, method (the one that produced each value: 0 fast, 1 hull), retries, and seconds\n"
      "(repeats x sets).");
}
