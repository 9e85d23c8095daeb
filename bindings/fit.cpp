// sqgrasp._core.fit: superquadric recovery (cpp/include/sqgrasp/fit.hpp); checks shapes, releases the GIL.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "arrays.hpp"
#include "sqgrasp/fit.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;

void expose_fit(py::module_& m) {
  py::class_<FitResult>(m, "FitResult", "One fitted superquadric (sqgrasp::FitResult).")
      .def_property_readonly("shape", [](const FitResult& r) { return r.shape; })
      .def_readonly("inlier_probability", &FitResult::inlier_probability)
      .def_readonly("residual", &FitResult::residual)
      .def_readonly("iterations", &FitResult::iterations)
      .def_readonly("em_iterations", &FitResult::em_iterations)
      .def_readonly("switches", &FitResult::switches)
      .def_readonly("sigma", &FitResult::sigma);
  m.def(
      "fit_superquadric",
      [](const DoubleArray& points, double outlier_ratio, int max_em_iterations, double em_tolerance, int max_switches,
         int max_lm_iterations, int max_search_points, std::uint64_t seed, bool taper, bool bend) {
        require_shape(points, "points", 3);
        // (N, 3) row-major is the 3 x N column-major layout of Eigen::Matrix3Xd: copied once, no transpose.
        const Eigen::Matrix3Xd p = Eigen::Map<const Eigen::Matrix3Xd>(points.data(), 3, points.shape(0));
        FitOptions o;
        o.outlier_ratio = outlier_ratio;
        o.max_em_iterations = max_em_iterations;
        o.em_tolerance = em_tolerance;
        o.max_switches = max_switches;
        o.max_lm_iterations = max_lm_iterations;
        o.max_search_points = max_search_points;
        o.seed = seed;
        o.taper = taper;
        o.bend = bend;
        py::gil_scoped_release release;
        return fit(p, o);
      },
      py::arg("points"), py::arg("outlier_ratio") = 0.1, py::arg("max_em_iterations") = 20,
      py::arg("em_tolerance") = 1e-3, py::arg("max_switches") = 2, py::arg("max_lm_iterations") = 10,
      py::arg("max_search_points") = 500, py::arg("seed") = 0, py::arg("taper") = false, py::arg("bend") = false,
      "Fit one superquadric to (N, 3) points; std::invalid_argument becomes ValueError.");
}
