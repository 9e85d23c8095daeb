#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "arrays.hpp"
#include "sqgrasp/grasp_object.hpp"

namespace py = pybind11;
using namespace sqgrasp;

void expose_grasp_object(py::module_& m) {
  py::class_<GraspObject, std::shared_ptr<GraspObject>>(
      m, "GraspObject",
      "The object as the tester sees it: its prepared surface, material, centre, torque scale and collision "
      "structures, built once; every tester given it shares them.")
      .def(py::init([](const Vertices& v, const Faces& f, const std::string& material,
                       std::optional<Eigen::Vector3d> center, std::optional<double> torque_scale) {
             const Material mat = material_from_name(material);
             if (torque_scale && !center) throw py::value_error("torque_scale needs a center");
             if (center && torque_scale)
               return std::make_shared<GraspObject>(TriangleMesh{v, f}, mat, *center, *torque_scale);
             if (center) return std::make_shared<GraspObject>(TriangleMesh{v, f}, mat, *center);
             return std::make_shared<GraspObject>(TriangleMesh{v, f}, mat);
           }),
           py::arg("vertices"), py::arg("faces"), py::arg("object_material") = "metal", py::arg("center") = py::none(),
           py::arg("torque_scale") = py::none(), py::call_guard<py::gil_scoped_release>())
      .def_static(
          "from_prepared",
          [](const Vertices& v, const Faces& f, const MeshReport& input_report, const SurfaceRepairs& repairs,
             bool solid, const std::string& material, const Eigen::Vector3d& center, double torque_scale) {
            const Material mat = material_from_name(material);
            py::gil_scoped_release release;
            return std::make_shared<GraspObject>(PreparedSurface{TriangleMesh{v, f}, input_report, repairs, solid}, mat,
                                                 center, torque_scale);
          },
          py::arg("vertices"), py::arg("faces"), py::arg("input_report"), py::arg("repairs"), py::arg("solid"),
          py::arg("object_material"), py::arg("center"), py::arg("torque_scale"),
          "From prepare_surface's output (unchanged or moved rigidly) and what the mesh was: skips preparing again.")
      .def_property_readonly("material", [](const GraspObject& o) { return std::string(material_name(o.material())); })
      .def_property_readonly("center", &GraspObject::center)
      .def_property_readonly("torque_scale", &GraspObject::torque_scale)
      .def_property_readonly("solid", &GraspObject::solid)
      .def_property_readonly("input_report", &GraspObject::input_report)
      .def_property_readonly("repairs", &GraspObject::repairs)
      .def_property_readonly("vertices", [](const GraspObject& o) { return o.mesh().vertices; })
      .def_property_readonly("faces", [](const GraspObject& o) { return o.mesh().faces; })
      .def("contains", &GraspObject::contains, py::arg("point"),
           "Inside by the generalised winding number (> 1/2), on closed and open meshes.");
}
