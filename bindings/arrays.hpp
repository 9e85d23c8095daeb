// Helpers shared by the binding files: numpy <-> Eigen checks with errors that name the argument.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

namespace sqgrasp_py {
namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<int, py::array::c_style | py::array::forcecast>;

/// Raises ValueError unless `a` is (N, cols) (cols < 0: (N,)).
inline void require_shape(const py::array& a, const char* name, py::ssize_t cols) {
  const bool ok = cols < 0 ? a.ndim() == 1 : (a.ndim() == 2 && a.shape(1) == cols);
  if (ok) return;
  std::string shape = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += std::to_string(a.shape(i)) + (i + 1 < a.ndim() ? ", " : "");
  shape += a.ndim() == 1 ? ",)" : ")";
  std::string want = cols < 0 ? "(N,)" : "(N, " + std::to_string(cols) + ")";
  throw py::value_error(std::string(name) + " must have shape " + want + ", got " + shape);
}

}  // namespace sqgrasp_py
