#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstdint>
#include <optional>

#include "arrays.hpp"
#include "sqgrasp/grasp_batch.hpp"
#include "sqgrasp/grasp_tester.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::require_shape;

namespace {

py::dict contacts_dict(const Contacts& cs) {
  const py::ssize_t m = static_cast<py::ssize_t>(cs.size());
  DoubleArray pos({m, py::ssize_t(3)}), nrm({m, py::ssize_t(3)});
  py::array_t<double> mu(m), gap(m);
  py::array_t<int> link(m);
  auto p = pos.mutable_unchecked<2>();
  auto n = nrm.mutable_unchecked<2>();
  for (py::ssize_t i = 0; i < m; ++i) {
    for (int k = 0; k < 3; ++k) {
      p(i, k) = cs[i].position[k];
      n(i, k) = cs[i].normal[k];
    }
    mu.mutable_at(i) = cs[i].mu;
    gap.mutable_at(i) = cs[i].gap;
    link.mutable_at(i) = cs[i].link;
  }
  py::dict d;
  d["position"] = pos;
  d["normal"] = nrm;
  d["mu"] = mu;
  d["gap"] = gap;
  d["link"] = link;
  return d;
}

}  // namespace

void expose_tester(py::module_& m) {
  py::enum_<GraspStatus>(m, "GraspStatus")
      .value("ok", GraspStatus::Ok)
      .value("no_contact", GraspStatus::NoContact)
      .value("start_in_collision", GraspStatus::StartInCollision)
      .value("invalid_input", GraspStatus::InvalidInput)
      .value("step_limit", GraspStatus::StepLimit)
      .value("no_finger_contact", GraspStatus::NoFingerContact);

  py::class_<TesterOptions>(m, "TesterOptions")
      .def(py::init<>())
      .def_readwrite("contact_threshold", &TesterOptions::contact_threshold)
      .def_readwrite("start_distance", &TesterOptions::start_distance)
      .def_readwrite("backoff_step", &TesterOptions::backoff_step)
      .def_readwrite("max_backoff", &TesterOptions::max_backoff)
      .def_readwrite("merge_distance", &TesterOptions::merge_distance)
      .def_readwrite("cone_edges", &TesterOptions::cone_edges)
      .def_readwrite("compute_quality", &TesterOptions::compute_quality)
      .def_readwrite("compute_volume", &TesterOptions::compute_volume)
      .def_readwrite("max_iterations", &TesterOptions::max_iterations)
      .def_readwrite("reference_distances", &TesterOptions::reference_distances)
      .def(
          "validate", [](const TesterOptions& o) { validate(o); },
          "Raise ValueError naming the first option out of its range (the core's rules).");

  py::class_<GraspResult>(m, "GraspResult")
      .def_property_readonly("status", [](const GraspResult& r) { return static_cast<int>(r.status); })
      .def_property_readonly("status_name", [](const GraspResult& r) { return std::string(status_name(r.status)); })
      .def_readonly("quality", &GraspResult::quality)
      .def_readonly("volume", &GraspResult::volume)
      .def_property_readonly("contacts", [](const GraspResult& r) { return contacts_dict(r.contacts); })
      .def_readonly("link_mask", &GraspResult::link_mask)
      .def_readonly("dofs", &GraspResult::dofs)
      .def_readonly("joints", &GraspResult::joints)
      .def_property_readonly("breakaway",
                             [](const GraspResult& r) {
                               std::vector<bool> b(r.breakaway.begin(), r.breakaway.end());
                               return b;
                             })
      .def_property_readonly("palm_pose", [](const GraspResult& r) { return Eigen::Matrix4d(r.palm_pose.matrix()); })
      .def_readonly("approach_distance", &GraspResult::approach_distance)
      .def_readonly("backoff", &GraspResult::backoff)
      .def_readonly("min_gap", &GraspResult::min_gap)
      .def_readonly("close_iterations", &GraspResult::close_iterations)
      .def_readonly("distance_queries", &GraspResult::distance_queries)
      .def_property_readonly("times", [](const GraspResult& r) {
        py::dict d;
        d["place"] = r.times.place;
        d["approach"] = r.times.approach;
        d["close"] = r.times.close;
        d["contacts"] = r.times.contacts;
        d["quality"] = r.times.quality;
        return d;
      });

  m.def(
      "palm_pose_on_surface",
      [](const Eigen::Vector3d& p, const Eigen::Vector3d& n, double roll, double standoff) {
        return Eigen::Matrix4d(palm_pose_on_surface(p, n, roll, standoff).matrix());
      },
      py::arg("point"), py::arg("normal"), py::arg("roll"), py::arg("standoff") = 0.0,
      "Palm pose (4x4) for a surface grasp: +z = -normal, roll about the approach, palm face at point + standoff * "
      "normal.");
  m.def(
      "palm_pose_on_surface_for",
      [](const HandModel& hand, const Eigen::Vector3d& p, const Eigen::Vector3d& n, double roll, double standoff) {
        return Eigen::Matrix4d(palm_pose_on_surface(hand, p, n, roll, standoff).matrix());
      },
      py::arg("hand"), py::arg("point"), py::arg("normal"), py::arg("roll"), py::arg("standoff") = 0.0,
      "Palm pose (4x4) of `hand` for a surface grasp: its approach direction along -normal, roll about it, its "
      "approach point at point + standoff * normal.");
  m.def(
      "approach_frame", [](const HandModel& hand) { return Eigen::Matrix4d(approach_frame(hand).matrix()); },
      py::arg("hand"), "The hand's approach frame (4x4) in its palm frame: origin at the approach point, +z along it.");

  py::class_<GraspTester, std::shared_ptr<GraspTester>>(m, "GraspTester")
      .def(py::init([](std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
                       const TesterOptions& options) {
             if (!object) throw py::type_error("object must be a GraspObject, got None");
             return std::make_shared<GraspTester>(std::move(hand), std::move(object), options);
           }),
           py::arg("hand"), py::arg("object"), py::arg("options"))
      .def_property_readonly("object",
                             [](const GraspTester& t) { return std::const_pointer_cast<GraspObject>(t.object_ptr()); })
      .def_property_readonly("link_friction", &GraspTester::link_friction)
      .def_property_readonly(
          "distance_backend",
          [](const GraspTester& t) { return std::string(distance_backend_name(t.distance_backend())); },
          "Where the gaps come from: 'exact_parts' (GJK on each convex part against the object's box tree) or "
          "'fcl_reference' (FCL's mesh distance: reference_distances, or a hand whose meshes are not their parts).")
      .def(
          "test",
          [](const GraspTester& t, const Eigen::Vector3d& p, const Eigen::Vector3d& n, double roll, double spread) {
            py::gil_scoped_release release;
            return t.test(GraspRequest{p, n, roll, spread});
          },
          py::arg("point"), py::arg("normal"), py::arg("roll"), py::arg("spread"))
      .def(
          "test_pose",
          [](const GraspTester& t, const Eigen::Matrix4d& pose, double spread) {
            Eigen::Isometry3d iso;
            iso.matrix() = pose;
            if ((pose.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
              throw std::invalid_argument("palm_pose must be a rigid 4x4 transform with last row (0, 0, 0, 1)");
            py::gil_scoped_release release;
            return t.test_pose(iso, spread);
          },
          py::arg("palm_pose"), py::arg("spread"))
      .def(
          "test_many",
          [](const GraspTester& t, const DoubleArray& points, const DoubleArray& normals, const DoubleArray& rolls,
             const DoubleArray& spreads, int threads, bool with_contacts) {
            require_shape(points, "points", 3);
            require_shape(normals, "normals", 3);
            require_shape(rolls, "rolls", -1);
            require_shape(spreads, "spreads", -1);
            const py::ssize_t n = points.shape(0);
            if (normals.shape(0) != n || rolls.shape(0) != n || spreads.shape(0) != n)
              throw py::value_error("points, normals, rolls and spreads must have the same length");
            std::vector<GraspRequest> req(n);
            auto P = points.unchecked<2>();
            auto N = normals.unchecked<2>();
            auto R = rolls.unchecked<1>();
            auto S = spreads.unchecked<1>();
            for (py::ssize_t i = 0; i < n; ++i)
              req[i] = GraspRequest{{P(i, 0), P(i, 1), P(i, 2)}, {N(i, 0), N(i, 1), N(i, 2)}, R(i), S(i)};
            GraspBatch b;
            {
              py::gil_scoped_release release;
              b = test_batch(t, req, threads, with_contacts);
            }
            py::dict out;
            out["status"] = std::move(b.status);
            out["quality"] = std::move(b.quality);
            out["volume"] = std::move(b.volume);
            out["num_contacts"] = std::move(b.num_contacts);
            out["link_mask"] = py::array_t<std::uint64_t>(n, b.link_mask.data());
            out["dofs"] = std::move(b.dofs);
            out["joints"] = std::move(b.joints);
            out["breakaway"] = std::move(b.breakaway);
            out["palm_pose"] = py::cast(std::move(b.palm_pose)).attr("reshape")(n, 4, 4);
            out["approach_distance"] = std::move(b.approach_distance);
            out["backoff"] = std::move(b.backoff);
            out["min_gap"] = std::move(b.min_gap);
            out["close_iterations"] = std::move(b.close_iterations);
            out["distance_queries"] = std::move(b.distance_queries);
            out["times"] = std::move(b.times);
            if (with_contacts) {
              py::dict c;
              c["position"] = std::move(b.contact_position);
              c["normal"] = std::move(b.contact_normal);
              c["mu"] = std::move(b.contact_mu);
              c["gap"] = std::move(b.contact_gap);
              c["link"] = std::move(b.contact_link);
              c["grasp"] = std::move(b.contact_grasp);
              out["contacts"] = c;
            }
            return out;
          },
          py::arg("points"), py::arg("normals"), py::arg("rolls"), py::arg("spreads"), py::arg("threads") = 0,
          py::arg("contacts") = false);
}
