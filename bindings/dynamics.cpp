// Dynamic validation (sqgrasp::DynamicValidator): options, a validator bound to a tester, and one batch
// call over arrays (GIL released; the core checks every range).
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.hpp"
#include "sqgrasp/dynamics.hpp"

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;
using sqgrasp_py::IntArray;
using sqgrasp_py::require_shape;

void expose_dynamics(py::module_& m) {
  m.def("dynamic_outcome_names", []() {
    std::vector<std::string> names;
    for (int i = 0; i <= static_cast<int>(DynamicOutcome::NotRun); ++i)
      names.emplace_back(outcome_name(static_cast<DynamicOutcome>(i)));
    return names;
  });
  m.def("dynamics_protocol_names", []() {
    return std::vector<std::string>{protocol_name(DynamicsProtocol::SixAxis), protocol_name(DynamicsProtocol::Lift),
                                    protocol_name(DynamicsProtocol::Shake)};
  });

  py::class_<DynamicsOptions>(m, "DynamicsOptions")
      .def(py::init<>())
      .def_property(
          "protocol", [](const DynamicsOptions& o) { return std::string(protocol_name(o.protocol)); },
          [](DynamicsOptions& o, const std::string& name) { o.protocol = protocol_from_name(name); })
      .def_readwrite("density", &DynamicsOptions::density)
      .def_readwrite("hand_density", &DynamicsOptions::hand_density)
      .def_readwrite("finger_torque", &DynamicsOptions::finger_torque)
      .def_readwrite("finger_speed", &DynamicsOptions::finger_speed)
      .def_readwrite("finger_force", &DynamicsOptions::finger_force)
      .def_readwrite("finger_linear_speed", &DynamicsOptions::finger_linear_speed)
      .def_readwrite("non_backdrivable", &DynamicsOptions::non_backdrivable)
      .def_readwrite("time_step", &DynamicsOptions::time_step)
      .def_readwrite("solver_iterations", &DynamicsOptions::solver_iterations)
      .def_readwrite("settle_time", &DynamicsOptions::settle_time)
      .def_readwrite("phase_time", &DynamicsOptions::phase_time)
      .def_readwrite("gravity", &DynamicsOptions::gravity)
      .def_readwrite("max_displacement", &DynamicsOptions::max_displacement)
      .def_readwrite("max_rotation", &DynamicsOptions::max_rotation)
      .def_readwrite("settle_displacement", &DynamicsOptions::settle_displacement)
      .def_readwrite("settle_rotation", &DynamicsOptions::settle_rotation)
      .def_readwrite("friction_scale", &DynamicsOptions::friction_scale)
      .def_readwrite("contact_distance", &DynamicsOptions::contact_distance)
      .def_readwrite("margin", &DynamicsOptions::margin)
      .def_readwrite("convex_tolerance", &DynamicsOptions::convex_tolerance)
      .def_readwrite("lift_height", &DynamicsOptions::lift_height)
      .def_readwrite("lift_speed", &DynamicsOptions::lift_speed)
      .def_readwrite("lift_acceleration", &DynamicsOptions::lift_acceleration)
      .def_readwrite("hold_time", &DynamicsOptions::hold_time)
      .def_readwrite("link_mass_ratio", &DynamicsOptions::link_mass_ratio)
      .def_readwrite("shake_amplitude", &DynamicsOptions::shake_amplitude)
      .def_readwrite("shake_angle", &DynamicsOptions::shake_angle)
      .def_readwrite("shake_frequency", &DynamicsOptions::shake_frequency)
      .def_readwrite("shake_cycles", &DynamicsOptions::shake_cycles)
      .def_readwrite("rest_time", &DynamicsOptions::rest_time)
      .def_readwrite("rest_speed", &DynamicsOptions::rest_speed)
      .def_readwrite("rest_spin", &DynamicsOptions::rest_spin)
      .def(
          "validate", [](const DynamicsOptions& o) { validate(o); },
          "Raise ValueError naming the first option out of its range (the core's rules).");

  py::class_<DynamicValidator, std::shared_ptr<DynamicValidator>>(m, "DynamicValidator")
      .def(py::init(
               [](const GraspTester& t, const DynamicsOptions& o) { return std::make_shared<DynamicValidator>(t, o); }),
           py::arg("tester"), py::arg("options"))
      .def_property_readonly("object_mass", &DynamicValidator::object_mass)
      .def_property_readonly("object_is_convex", &DynamicValidator::object_is_convex)
      .def(
          "validate_many",
          [](const DynamicValidator& v, const IntArray& ok, const DoubleArray& palm_poses, const DoubleArray& joints,
             int threads) {
            require_shape(ok, "ok", -1);
            const py::ssize_t n = ok.shape(0);
            if (palm_poses.ndim() != 3 || palm_poses.shape(0) != n || palm_poses.shape(1) != 4 ||
                palm_poses.shape(2) != 4)
              throw py::value_error("palm_poses must have shape (N, 4, 4) with N the length of ok");
            if (joints.ndim() != 2 || joints.shape(0) != n)
              throw py::value_error("joints must have shape (N, J) with N the length of ok");
            std::vector<Eigen::Isometry3d> poses(n);
            std::vector<Eigen::VectorXd> q(n);
            std::vector<char> good(n);
            auto P = palm_poses.unchecked<3>();
            auto J = joints.unchecked<2>();
            auto K = ok.unchecked<1>();
            for (py::ssize_t i = 0; i < n; ++i) {
              for (int r = 0; r < 4; ++r)
                for (int c = 0; c < 4; ++c) poses[i].matrix()(r, c) = P(i, r, c);
              q[i].resize(joints.shape(1));
              for (py::ssize_t j = 0; j < joints.shape(1); ++j) q[i][j] = J(i, j);
              good[i] = K(i) != 0;
            }
            std::vector<DynamicsResult> res;
            {
              py::gil_scoped_release release;
              res = v.validate_many(poses, q, good, threads);
            }
            py::array_t<int> outcome(n), phase(n), steps(n);
            py::array_t<double> disp(n), rot(n), sdisp(n), srot(n);
            for (py::ssize_t i = 0; i < n; ++i) {
              outcome.mutable_at(i) = static_cast<int>(res[i].outcome);
              phase.mutable_at(i) = res[i].phase;
              steps.mutable_at(i) = res[i].steps;
              disp.mutable_at(i) = res[i].displacement;
              rot.mutable_at(i) = res[i].rotation;
              sdisp.mutable_at(i) = res[i].settle_displacement;
              srot.mutable_at(i) = res[i].settle_rotation;
            }
            py::dict d;
            d["outcome"] = outcome;
            d["phase"] = phase;
            d["steps"] = steps;
            d["displacement"] = disp;
            d["rotation"] = rot;
            d["settle_displacement"] = sdisp;
            d["settle_rotation"] = srot;
            return d;
          },
          py::arg("ok"), py::arg("palm_poses"), py::arg("joints"), py::arg("threads") = 0)
      .def(
          "validate_trajectory",
          [](const DynamicValidator& v, const Eigen::Matrix4d& palm_pose, const Eigen::VectorXd& joints,
             int record_every) {
            Eigen::Isometry3d pose;
            pose.matrix() = palm_pose;
            std::vector<TrajectoryPoint> traj;
            DynamicsResult r;
            {
              py::gil_scoped_release release;
              r = v.validate(pose, joints, record_every, traj);
            }
            const auto k = static_cast<py::ssize_t>(traj.size());
            py::array_t<double> time(k), poses({k, py::ssize_t{4}, py::ssize_t{4}});
            py::array_t<int> phase(k);
            auto P = poses.mutable_unchecked<3>();
            for (py::ssize_t i = 0; i < k; ++i) {
              time.mutable_at(i) = traj[i].time;
              phase.mutable_at(i) = traj[i].phase;
              for (int a = 0; a < 4; ++a)
                for (int b = 0; b < 4; ++b) P(i, a, b) = traj[i].object_in_palm.matrix()(a, b);
            }
            py::dict d;
            d["outcome"] = static_cast<int>(r.outcome);
            d["phase"] = r.phase;
            d["steps"] = r.steps;
            d["displacement"] = r.displacement;
            d["rotation"] = r.rotation;
            d["settle_displacement"] = r.settle_displacement;
            d["settle_rotation"] = r.settle_rotation;
            d["time"] = time;
            d["trajectory_phase"] = phase;
            d["object_in_palm"] = poses;
            return d;
          },
          py::arg("palm_pose"), py::arg("joints"), py::arg("record_every"),
          "One validation recording the object's pose relative to the palm every record_every steps.");
}
