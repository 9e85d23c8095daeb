// sqgrasp._core.hand_frame_features (cpp/include/sqgrasp/hand_frame_features.hpp): checks shapes, copies
// (N, 3) rows into Eigen's 3 x N columns, releases the GIL.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "arrays.hpp"
#include "sqgrasp/hand_frame_features.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;

namespace {
Eigen::Matrix3Xd columns(const DoubleArray& a, const char* name) {
  require_shape(a, name, 3);
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, a.shape(0));
}
Eigen::VectorXd vector(const DoubleArray& a, const char* name) {
  require_shape(a, name, -1);
  return Eigen::Map<const Eigen::VectorXd>(a.data(), a.shape(0));
}
}  // namespace

void expose_hand_frame_features(py::module_& m) {
  m.def(
      "hand_frame_features",
      [](const DoubleArray& cloud, const Eigen::Vector3d& center, double extent, const DoubleArray& points,
         const DoubleArray& normals, const DoubleArray& rolls, const DoubleArray& spreads) {
        const Eigen::Matrix3Xd c = columns(cloud, "cloud"), p = columns(points, "points"),
                               n = columns(normals, "normals");
        const Eigen::VectorXd r = vector(rolls, "rolls"), s = vector(spreads, "spreads");
        py::gil_scoped_release release;
        return hand_frame_features(c, center, extent, p, n, r, s);
      },
      py::arg("cloud"), py::arg("center"), py::arg("extent"), py::arg("points"), py::arg("normals"), py::arg("rolls"),
      py::arg("spreads"),
      "Layout sqgrasp.handframe.v1 features (N, 207) of N grasps on an object whose surface is cloud (K, 3) mm; "
      "std::invalid_argument becomes ValueError.");
}
