// sqgrasp._core hand types: HandModel (read from a hand file), HandState and the friction table.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "arrays.hpp"
#include "sqgrasp/hand.hpp"
#include "sqgrasp/materials.hpp"

#include <string>
#include <vector>

namespace py = pybind11;
using namespace sqgrasp;
using sqgrasp_py::DoubleArray;

namespace {
py::tuple mesh_tuple(const TriangleMesh& m) { return py::make_tuple(m.vertices, m.faces); }

const LinkModel& link_at(const HandModel& h, int i) {
  if (i < 0 || i >= h.num_links())
    throw py::value_error("link = " + std::to_string(i) + " is out of range: allowed 0 <= link < " +
                          std::to_string(h.num_links()));
  return h.links()[static_cast<size_t>(i)];
}

Eigen::Isometry3d isometry(const Eigen::Matrix4d& m) {
  Eigen::Isometry3d t;
  t.matrix() = m;
  return t;
}

DoubleArray stack(const std::vector<Eigen::Isometry3d>& poses) {
  DoubleArray out({static_cast<py::ssize_t>(poses.size()), py::ssize_t(4), py::ssize_t(4)});
  auto o = out.mutable_unchecked<3>();
  for (size_t b = 0; b < poses.size(); ++b)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) o(static_cast<py::ssize_t>(b), r, c) = poses[b].matrix()(r, c);
  return out;
}

std::vector<bool> flags(const std::vector<char>& f) { return std::vector<bool>(f.begin(), f.end()); }
}  // namespace

void expose_hand(py::module_& m) {
  m.def(
      "material_names",
      [] {
        std::vector<std::string> names;
        for (int i = 0; i < kNumMaterials; ++i) names.emplace_back(material_name(static_cast<Material>(i)));
        return names;
      },
      "The seven materials of GraspIt!'s friction table, in table order.");
  m.def(
      "static_friction",
      [](const std::string& a, const std::string& b) {
        return static_friction(material_from_name(a), material_from_name(b));
      },
      py::arg("a"), py::arg("b"), "Static friction coefficient between two materials (by name).");

  py::class_<HandState>(m, "HandState",
                        "Per-grasp kinematic state: DOF and joint values (rad, or mm for mm DOFs and prismatic "
                        "joints), stop and breakaway flags.")
      .def_readonly("dofs", &HandState::dofs)
      .def_readonly("joints", &HandState::joints)
      .def_property_readonly("stopped", [](const HandState& s) { return flags(s.stopped); })
      .def_property_readonly("breakaway", [](const HandState& s) { return flags(s.breakaway); })
      .def("copy", [](const HandState& s) { return HandState(s); });

  py::class_<HandModel, std::shared_ptr<HandModel>>(m, "HandModel",
                                                    "A serial-chain hand read from a hand file (immutable).")
      .def_static("load", &HandModel::load, py::arg("path"), "Read a hand file (JSON).")
      .def_static("from_json_text", &HandModel::from_json_text, py::arg("text"), py::arg("source") = "<string>")
      .def_static("barrett", &HandModel::barrett,
                  "The shipped Barrett hand: $SQGRASP_HANDS_DIR/barrett.json when that file exists, else the copy "
                  "compiled into the library.")
      .def_static(
          "default_hands_dir", &HandModel::default_hands_dir,
          "$SQGRASP_HANDS_DIR, else the installed hand folder beside the binary; RuntimeError when neither exists.")
      .def_property_readonly("name", &HandModel::name)
      .def_property_readonly("source", &HandModel::source)
      .def_property_readonly("num_dofs", &HandModel::num_dofs)
      .def_property_readonly("num_joints", &HandModel::num_joints)
      .def_property_readonly("num_links", &HandModel::num_links)
      .def_property_readonly("dof_names",
                             [](const HandModel& h) {
                               std::vector<std::string> v;
                               for (const auto& d : h.dofs()) v.push_back(d.name);
                               return v;
                             })
      .def_property_readonly("dof_types",
                             [](const HandModel& h) {
                               std::vector<std::string> v;
                               for (const auto& d : h.dofs())
                                 v.push_back(d.type == DofType::Rigid ? "rigid" : "breakaway");
                               return v;
                             })
      .def_property_readonly(
          "dof_units",
          [](const HandModel& h) {
            std::vector<std::string> v;
            for (const auto& d : h.dofs()) v.push_back(d.unit == DofUnit::Mm ? "mm" : "rad");
            return v;
          },
          "\"rad\" or \"mm\" per DOF: the unit of its value, limits and close velocity.")
      .def_property_readonly(
          "dof_limits",
          [](const HandModel& h) {
            Eigen::MatrixX2d l(h.num_dofs(), 2);
            for (int i = 0; i < h.num_dofs(); ++i) l.row(i) << h.dofs()[i].min, h.dofs()[i].max;
            return l;
          },
          "(D, 2) [min, max] in each DOF's unit (dof_units), the tightest of the DOF's and its joints' limits.")
      .def_property_readonly("dof_close_velocities",
                             [](const HandModel& h) {
                               Eigen::VectorXd v(h.num_dofs());
                               for (int i = 0; i < h.num_dofs(); ++i) v[i] = h.dofs()[i].close_velocity;
                               return v;
                             })
      .def("dof_joints", &HandModel::dof_joints, py::arg("dof"))
      .def_property_readonly("joint_names", &HandModel::joint_names)
      .def_property_readonly(
          "joint_types",
          [](const HandModel& h) {
            std::vector<std::string> v;
            for (const auto& j : h.joints())
              v.push_back(j.type == JointType::DH ? "dh" : j.type == JointType::Revolute ? "revolute" : "prismatic");
            return v;
          },
          "\"dh\", \"revolute\" or \"prismatic\" per joint.")
      .def_property_readonly("joint_dofs",
                             [](const HandModel& h) {
                               std::vector<int> v;
                               for (const auto& j : h.joints()) v.push_back(j.dof);
                               return v;
                             })
      .def_property_readonly("joint_ratios",
                             [](const HandModel& h) {
                               Eigen::VectorXd v(h.num_joints());
                               for (int i = 0; i < h.num_joints(); ++i) v[i] = h.joints()[i].ratio;
                               return v;
                             })
      .def_property_readonly("joint_limits",
                             [](const HandModel& h) {
                               Eigen::MatrixX2d l(h.num_joints(), 2);
                               for (int i = 0; i < h.num_joints(); ++i)
                                 l.row(i) << h.joints()[i].min, h.joints()[i].max;
                               return l;
                             })
      .def_property_readonly(
          "joint_dh",
          [](const HandModel& h) {
            Eigen::MatrixXd l(h.num_joints(), 4);
            for (int i = 0; i < h.num_joints(); ++i) {
              const auto& j = h.joints()[i];
              l.row(i) << j.theta_offset, j.d, j.a, j.alpha;
            }
            return l;
          },
          "(J, 4) [theta_offset rad, d mm, a mm, alpha rad] (zeros for a general joint).")
      .def_property_readonly("link_names",
                             [](const HandModel& h) {
                               std::vector<std::string> v;
                               for (const auto& b : h.links()) v.push_back(b.name);
                               return v;
                             })
      .def_property_readonly("link_materials",
                             [](const HandModel& h) {
                               std::vector<std::string> v;
                               for (const auto& b : h.links()) v.push_back(material_name(b.material));
                               return v;
                             })
      .def_property_readonly("link_chains",
                             [](const HandModel& h) {
                               std::vector<int> v;
                               for (const auto& b : h.links()) v.push_back(b.chain);
                               return v;
                             })
      .def_property_readonly("link_joints",
                             [](const HandModel& h) {
                               std::vector<int> v;
                               for (const auto& b : h.links()) v.push_back(b.joint);
                               return v;
                             })
      .def(
          "link_mesh", [](const HandModel& h, int i) { return mesh_tuple(link_at(h, i).mesh); }, py::arg("link"),
          "(vertices, faces) of all the link's parts, in the link frame.")
      .def(
          "link_parts",
          [](const HandModel& h, int i) {
            py::list out;
            for (const auto& p : link_at(h, i).parts) out.append(mesh_tuple(p));
            return out;
          },
          py::arg("link"), "The link's convex parts as (vertices, faces) pairs, in the link frame.")
      .def_property_readonly("chain_names",
                             [](const HandModel& h) {
                               std::vector<std::string> v;
                               for (const auto& c : h.chains()) v.push_back(c.name);
                               return v;
                             })
      .def_property_readonly("chain_bases",
                             [](const HandModel& h) {
                               std::vector<Eigen::Isometry3d> v;
                               for (const auto& c : h.chains()) v.push_back(c.base);
                               return stack(v);
                             })
      .def_property_readonly("chain_links",
                             [](const HandModel& h) {
                               std::vector<std::vector<int>> v;
                               for (const auto& c : h.chains()) v.push_back(c.links);
                               return v;
                             })
      .def_property_readonly("approach_direction", &HandModel::approach_direction)
      .def_property_readonly("approach_point", &HandModel::approach_point)
      .def_property_readonly("self_collision_pairs", &HandModel::self_collision_pairs)
      .def("collides", &HandModel::collides, py::arg("link_a"), py::arg("link_b"))
      .def(
          "friction",
          [](const HandModel& h, int link, const std::string& material) {
            return h.friction(link, material_from_name(material));
          },
          py::arg("link"), py::arg("material"))
      .def("initial_state", &HandModel::initial_state, py::arg("dof_values"))
      .def(
          "joints_for",
          [](const HandModel& h, const HandState& s, const Eigen::VectorXd& dofs) {
            Eigen::VectorXd j;
            h.joints_for(s, dofs, j);
            return j;
          },
          py::arg("state"), py::arg("dof_values"))
      .def("advance", &HandModel::advance, py::arg("state"), py::arg("dof_values"))
      .def("stop_from_link", &HandModel::stop_from_link, py::arg("state"), py::arg("link"))
      .def("dof_can_close", &HandModel::dof_can_close, py::arg("state"), py::arg("dof"))
      .def("clear_stops", &HandModel::clear_stops, py::arg("state"))
      .def(
          "link_poses",
          [](const HandModel& h, const Eigen::Matrix4d& palm, const Eigen::VectorXd& joints) {
            std::vector<Eigen::Isometry3d> poses;
            h.link_poses(isometry(palm), joints, poses);
            return stack(poses);
          },
          py::arg("palm_pose"), py::arg("joints"), "(B, 4, 4) world pose of every link, palm first.");
}
