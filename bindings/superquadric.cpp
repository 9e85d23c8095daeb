#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "arrays.hpp"
#include "sqgrasp/superquadric.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;

namespace {
// (N,) x (N,) -> (N, 3) through a per-point member function.
template <class F>
DoubleArray map_angles(const DoubleArray& eta, const DoubleArray& omega, F&& f) {
  require_shape(eta, "eta", -1);
  require_shape(omega, "omega", -1);
  if (eta.shape(0) != omega.shape(0)) throw py::value_error("eta and omega must have the same length");
  const py::ssize_t n = eta.shape(0);
  DoubleArray out({n, py::ssize_t(3)});
  auto e = eta.unchecked<1>();
  auto w = omega.unchecked<1>();
  auto o = out.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const Eigen::Vector3d p = f(e(i), w(i));
    for (int k = 0; k < 3; ++k) o(i, k) = p[k];
  }
  return out;
}

// (N, 3) -> (N, 3) through a per-point function.
template <class F>
DoubleArray map_points(const DoubleArray& pts, F&& f) {
  require_shape(pts, "points", 3);
  const py::ssize_t n = pts.shape(0);
  DoubleArray out({n, py::ssize_t(3)});
  auto p = pts.unchecked<2>();
  auto o = out.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < n; ++i) {
    const Eigen::Vector3d r = f(Eigen::Vector3d(p(i, 0), p(i, 1), p(i, 2)));
    for (int k = 0; k < 3; ++k) o(i, k) = r[k];
  }
  return out;
}
}  // namespace

void expose_superquadric(py::module_& m) {
  m.def("spow", &spow, py::arg("x"), py::arg("e"), "Signed power sign(x)|x|^e.");
  py::class_<Superquadric>(m, "Superquadric", "Superellipsoid of eq. (1), scaled to a largest extent in mm.")
      .def(py::init<double, double, const Eigen::Vector3d&, double>(), py::arg("e1"), py::arg("e2"),
           py::arg("a") = Eigen::Vector3d::Ones(), py::arg("extent") = 180.0)
      .def_static(
          "with_axes",
          [](double e1, double e2, const Eigen::Vector3d& semi_axes, const Eigen::Matrix4d& pose) {
            require_rigid(pose);
            Eigen::Isometry3d iso;
            iso.matrix() = pose;
            return Superquadric::with_axes(e1, e2, semi_axes, iso);
          },
          py::arg("e1"), py::arg("e2"), py::arg("semi_axes"), py::arg("pose") = Eigen::Matrix4d::Identity(),
          "Semi-axes in mm and a rigid pose (own frame -> world); every query is then world-frame.")
      .def_property_readonly("pose", [](const Superquadric& s) { return Eigen::Matrix4d(s.pose().matrix()); })
      .def_property_readonly("posed", &Superquadric::posed)
      .def_property_readonly("e1", &Superquadric::e1)
      .def_property_readonly("e2", &Superquadric::e2)
      .def_property_readonly("a", &Superquadric::a)
      .def_property_readonly("semi_axes", &Superquadric::semi_axes)
      .def_property_readonly("extent", &Superquadric::extent)
      .def(
          "deformed",
          [](const Superquadric& s, double kx, double ky, double k, double alpha) {
            return s.deformed({kx, ky, k, alpha});
          },
          py::arg("kx") = 0.0, py::arg("ky") = 0.0, py::arg("k") = 0.0, py::arg("alpha") = 0.0,
          "This superquadric tapered (kx, ky) and bent (curvature k in 1/mm, plane angle alpha); see Deformation.")
      .def_property_readonly("deformation",
                             [](const Superquadric& s) {
                               const Deformation& d = s.deformation();
                               return py::make_tuple(d.kx, d.ky, d.k, d.alpha);
                             })
      .def_property_readonly("is_deformed", &Superquadric::is_deformed)
      .def(
          "surface_points",
          [](const Superquadric& s, const DoubleArray& eta, const DoubleArray& omega) {
            return map_angles(eta, omega, [&](double a, double b) { return s.surface_point(a, b); });
          },
          py::arg("eta"), py::arg("omega"))
      .def(
          "normals",
          [](const Superquadric& s, const DoubleArray& eta, const DoubleArray& omega) {
            return map_angles(eta, omega, [&](double a, double b) { return s.normal(a, b); });
          },
          py::arg("eta"), py::arg("omega"))
      .def(
          "inside_outside",
          [](const Superquadric& s, const DoubleArray& pts) {
            require_shape(pts, "points", 3);
            const py::ssize_t n = pts.shape(0);
            DoubleArray out(n);
            auto p = pts.unchecked<2>();
            auto o = out.mutable_unchecked<1>();
            for (py::ssize_t i = 0; i < n; ++i) o(i) = s.inside_outside({p(i, 0), p(i, 1), p(i, 2)});
            return out;
          },
          py::arg("points"))
      .def(
          "ray_points",
          [](const Superquadric& s, const DoubleArray& u) {
            require_shape(u, "u", 3);
            const py::ssize_t n = u.shape(0);
            DoubleArray out({n, py::ssize_t(3)});
            auto p = u.unchecked<2>();
            auto o = out.mutable_unchecked<2>();
            for (py::ssize_t i = 0; i < n; ++i) {
              const Eigen::Vector3d r = s.ray_point({p(i, 0), p(i, 1), p(i, 2)});
              for (int k = 0; k < 3; ++k) o(i, k) = r[k];
            }
            return out;
          },
          py::arg("u"))
      .def(
          "undeformed_local_points",
          [](const Superquadric& s, const DoubleArray& pts) {
            return map_points(pts, [&](const Eigen::Vector3d& x) { return s.undeformed_local(x); });
          },
          py::arg("points"), "World points in the undeformed superquadric's own frame.")
      .def(
          "project_points",
          [](const Superquadric& s, const DoubleArray& pts) {
            return map_points(pts, [&](const Eigen::Vector3d& x) { return s.project(x); });
          },
          py::arg("points"), "Each point moved onto the surface along the (deformed) superquadric's radius.")
      .def(
          "mesh",
          [](const Superquadric& s, int resolution) {
            TriangleMesh t = s.mesh(resolution);
            return py::make_tuple(t.vertices, t.faces);
          },
          py::arg("resolution") = 25, "(vertices (V,3) float64, faces (F,3) int32) of the paper tessellation.");
}
