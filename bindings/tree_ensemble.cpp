// sqgrasp._core.TreeEnsemble: the tree-sum evaluator (cpp/include/sqgrasp/tree_ensemble.hpp); copies the
// node arrays once, checks shapes, releases the GIL while predicting.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cstdint>
#include <vector>

#include "arrays.hpp"
#include "sqgrasp/tree_ensemble.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;
using Int32Array = py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>;

namespace {
template <class T, class A>
std::vector<T> vector_of(const A& a, const char* name) {
  require_shape(a, name, -1);
  return std::vector<T>(a.data(), a.data() + a.shape(0));
}
}  // namespace

void expose_tree_ensemble(py::module_& m) {
  py::class_<TreeEnsemble>(m, "TreeEnsemble",
                           "A sum of regression trees as flat node arrays (sqgrasp::TreeEnsemble): a split node "
                           "(feature >= 0) sends a row left when row[feature] <= threshold, a leaf adds value.")
      .def(py::init([](const Int32Array& feature, const DoubleArray& threshold, const Int32Array& left,
                       const Int32Array& right, const DoubleArray& value, const Int32Array& roots, double baseline,
                       int n_features) {
             return TreeEnsemble(vector_of<std::int32_t>(feature, "feature"), vector_of<double>(threshold, "threshold"),
                                 vector_of<std::int32_t>(left, "left"), vector_of<std::int32_t>(right, "right"),
                                 vector_of<double>(value, "value"), vector_of<std::int32_t>(roots, "roots"), baseline,
                                 n_features);
           }),
           py::arg("feature"), py::arg("threshold"), py::arg("left"), py::arg("right"), py::arg("value"),
           py::arg("roots"), py::arg("baseline"), py::arg("n_features"))
      .def(
          "predict",
          [](const TreeEnsemble& t, const DoubleArray& X) {
            require_shape(X, "X", t.n_features());
            const Eigen::Map<const TreeEnsemble::RowMatrix> x(X.data(), X.shape(0), X.shape(1));
            py::gil_scoped_release release;
            return Eigen::VectorXd(t.predict(x));
          },
          py::arg("X"), "One prediction per row of X (N, n_features).")
      .def_property_readonly("n_features", &TreeEnsemble::n_features)
      .def_property_readonly("n_trees", &TreeEnsemble::n_trees)
      .def_property_readonly("n_nodes", &TreeEnsemble::n_nodes);
}
