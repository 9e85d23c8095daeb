#include "sqgrasp/wrench_space.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace sqgrasp {

namespace {
constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

std::string vec_str(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "(" << v[0] << ", " << v[1] << ", " << v[2] << ")";
  return s.str();
}

void check_contact(const Contact& c, std::size_t i) {
  const std::string at = "contacts[" + std::to_string(i) + "].";
  if (!c.position.allFinite()) fail(at + "position = " + vec_str(c.position) + " must be finite");
  if (!c.normal.allFinite()) fail(at + "normal = " + vec_str(c.normal) + " must be finite");
  if (!(c.normal.norm() >= 1e-12))
    fail(at + "normal = " + vec_str(c.normal) + " is zero: allowed any finite direction of length >= 1e-12");
  if (!(c.mu >= 0.0) || !std::isfinite(c.mu)) {
    std::ostringstream s;
    s << at << "mu = " << c.mu << " is out of range: allowed 0 <= mu < inf";
    fail(s.str());
  }
}
}  // namespace

void tangent_frame(const Eigen::Vector3d& n, Eigen::Vector3d& t1, Eigen::Vector3d& t2) {
  // GraspIt!'s 1e-9 test: a normal this close to X gives a useless n x X, so it uses Z instead.
  if (std::abs(n.dot(Eigen::Vector3d::UnitX())) > 1.0 - 1e-9) {
    t1 = n.cross(Eigen::Vector3d::UnitZ()).normalized();
  } else {
    t1 = n.cross(Eigen::Vector3d::UnitX()).normalized();
  }
  t2 = n.cross(t1);
}

Eigen::Index num_contact_wrenches(const Contacts& contacts, int cone_edges) {
  Eigen::Index rows = 0;
  for (const Contact& c : contacts) rows += c.mu > 0.0 ? cone_edges : 1;
  return rows;
}

Wrenches contact_wrenches(const Contacts& contacts, const Eigen::Vector3d& center, double torque_scale,
                          int cone_edges) {
  if (cone_edges < 3 || cone_edges > 1024)
    fail("cone_edges = " + std::to_string(cone_edges) + " is out of range: allowed 3 <= cone_edges <= 1024");
  if (!(torque_scale > 0.0) || !std::isfinite(torque_scale)) {
    std::ostringstream s;
    s << "torque_scale = " << torque_scale << " is out of range: allowed 0 < torque_scale < inf (mm)";
    fail(s.str());
  }
  if (!center.allFinite()) fail("center = " + vec_str(center) + " must be finite");
  for (std::size_t i = 0; i < contacts.size(); ++i) check_contact(contacts[i], i);

  Wrenches w(num_contact_wrenches(contacts, cone_edges), 6);
  const double inv_r = 1.0 / torque_scale;
  Eigen::Index row = 0;
  for (const Contact& c : contacts) {
    const Eigen::Vector3d n = c.normal.normalized();
    const Eigen::Vector3d r = c.position - center;
    auto put = [&](const Eigen::Vector3d& f) {
      w.row(row).head<3>() = f.transpose();
      w.row(row).tail<3>() = (r.cross(f) * inv_r).transpose();
      ++row;
    };
    if (c.mu == 0.0) {
      // A frictionless contact can only push along its normal: one wrench, not k equal ones.
      put(n);
      continue;
    }
    Eigen::Vector3d t1, t2;
    tangent_frame(n, t1, t2);
    for (int j = 0; j < cone_edges; ++j) {
      const double a = 2.0 * kPi * j / cone_edges;
      put(n + c.mu * (std::cos(a) * t1 + std::sin(a) * t2));
    }
  }
  return w;
}

}  // namespace sqgrasp
