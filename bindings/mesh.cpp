#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include "arrays.hpp"
#include "sqgrasp/mesh.hpp"

namespace py = pybind11;
using namespace sqgrasp;

void expose_mesh(py::module_& m) {
  py::class_<MeshReport>(m, "MeshReport", "What check_mesh found about a triangle mesh.")
      .def_readonly("finite", &MeshReport::finite)
      .def_readonly("indices_valid", &MeshReport::indices_valid)
      .def_readonly("closed", &MeshReport::closed)
      .def_readonly("consistently_oriented", &MeshReport::consistently_oriented)
      .def_readonly("degenerate_faces", &MeshReport::degenerate_faces)
      .def_readonly("signed_volume", &MeshReport::signed_volume)
      .def_readonly("euler_characteristic", &MeshReport::euler_characteristic)
      .def_readonly("boundary_edges", &MeshReport::boundary_edges)
      .def_readonly("nonmanifold_edges", &MeshReport::nonmanifold_edges)
      .def_readonly("components", &MeshReport::components)
      .def_readonly("faces", &MeshReport::faces)
      .def_readonly("vertices", &MeshReport::vertices)
      .def_property_readonly("usable", &MeshReport::usable)
      .def_property_readonly("ok", &MeshReport::ok)
      .def_property_readonly("problem", &MeshReport::problem);

  py::class_<SurfaceRepairs>(m, "SurfaceRepairs", "What prepare_surface changed.")
      .def_readonly("merged_vertices", &SurfaceRepairs::merged_vertices)
      .def_readonly("dropped_faces", &SurfaceRepairs::dropped_faces)
      .def_readonly("unreferenced_vertices", &SurfaceRepairs::unreferenced_vertices)
      .def_readonly("flipped_faces", &SurfaceRepairs::flipped_faces)
      .def_readonly("merge_tolerance", &SurfaceRepairs::merge_tolerance);

  m.def(
      "prepare_surface",
      [](const Vertices& v, const Faces& f, double tol) {
        SurfaceRepairs repairs;
        TriangleMesh out = prepare_surface(TriangleMesh{v, f}, tol, &repairs);
        return py::make_tuple(std::move(out.vertices), std::move(out.faces), repairs);
      },
      py::arg("vertices"), py::arg("faces"), py::arg("merge_tolerance") = -1.0,
      "The surface the tester uses from any triangle mesh: (vertices, faces, SurfaceRepairs).");
  m.def(
      "volume_centroid",
      [](const Vertices& v, const Faces& f) {
        return volume_centroid(TriangleMesh{v, f});
      },
      py::arg("vertices"), py::arg("faces"), "Centroid of the solid a closed, outward mesh encloses.");

  m.def(
      "check_mesh",
      [](const Vertices& v, const Faces& f) {
        return check_mesh(TriangleMesh{v, f});
      },
      py::arg("vertices"), py::arg("faces"),
      "Closedness, orientation, degeneracy and signed volume of a triangle mesh.");
  m.def(
      "surface_centroid",
      [](const Vertices& v, const Faces& f) {
        return surface_centroid(TriangleMesh{v, f});
      },
      py::arg("vertices"), py::arg("faces"), "Area-weighted centroid of the surface (GraspIt!'s default CoG).");
  m.def(
      "max_radius",
      [](const Vertices& v, const Faces& f, const Eigen::Vector3d& c) {
        return max_radius(TriangleMesh{v, f}, c);
      },
      py::arg("vertices"), py::arg("faces"), py::arg("center"),
      "Largest distance from center to a vertex (GraspIt!'s torque scale), computed as the tester does.");
}
