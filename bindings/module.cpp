// sqgrasp._core: the thin pybind11 layer over the C++ core. One expose_*() per topic, each in its
// own file; conversions, shape checks, GIL release and error translation only.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void expose_mesh(py::module_& m);
void expose_superquadric(py::module_& m);
void expose_hand(py::module_& m);
void expose_quality(py::module_& m);
void expose_grasp_object(py::module_& m);
void expose_tester(py::module_& m);
void expose_fit(py::module_& m);
void expose_dynamics(py::module_& m);
void expose_tree_ensemble(py::module_& m);
void expose_hand_frame_features(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "sqgrasp C++ core: superquadrics, the Barrett hand, the grasp tester and grasp quality.";
  expose_mesh(m);
  expose_superquadric(m);
  expose_hand(m);
  expose_quality(m);
  expose_grasp_object(m);
  expose_tester(m);
  expose_fit(m);
  expose_dynamics(m);
  expose_tree_ensemble(m);
  expose_hand_frame_features(m);
}
