// HandModel::build: the one place a HandModel is made (hand_builder.hpp). It checks a HandDescription
// and computes every invariant the model keeps; the readers (hand_file.cpp's JSON reader, later URDF
// and MJCF ones) only fill the description. Errors name the field by its hand-file path.
#include "sqgrasp/hand_builder.hpp"
#include "sqgrasp/primitives.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <stdexcept>

namespace sqgrasp {

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string at(const std::string& path, size_t i) { return path + "[" + std::to_string(i) + "]"; }
std::string quoted(const std::string& s) { return "\"" + s + "\""; }

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::invalid_argument(path + ": " + what);
}

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void check_finite(double v, const std::string& path) {
  if (!std::isfinite(v)) fail(path, "expected a finite number, got " + num(v));
}

// Limits in rad (shown in degrees too) or, for mm DOFs and prismatic joints, in mm.
void check_limits(double lo, double hi, const std::string& path, bool mm = false) {
  check_finite(lo, join(path, "min"));
  check_finite(hi, join(path, "max"));
  if (lo > hi)
    fail(path, "min = " + num(lo) + " > max = " + num(hi) +
                   (mm ? " mm" : " rad (" + num(lo / kDeg) + " > " + num(hi / kDeg) + " deg)") +
                   ": allowed min <= max");
}

// A range for messages, in the unit of its DOF.
std::string shown_range(double lo, double hi, bool mm) {
  const std::string r = "[" + num(lo) + ", " + num(hi) + "]";
  return mm ? r + " mm" : r + " rad ([" + num(lo / kDeg) + ", " + num(hi / kDeg) + "] deg)";
}

void check_name(const std::string& name, const std::string& path) {
  if (name.empty()) fail(join(path, "name"), "expected a non-empty name");
}
}  // namespace

void check_convex_part(const TriangleMesh& part, const std::string& what) {
  const MeshReport r = check_mesh(part);
  if (!r.ok()) fail(what, "expected a closed, outward mesh: " + r.problem());
  const Eigen::Index nv = part.vertices.rows(), nf = part.faces.rows();
  const double size = (part.vertices.colwise().maxCoeff() - part.vertices.colwise().minCoeff()).norm();
  const double tol = 1e-9 * size;
  // Every face's plane supports the part: no vertex lies outside it by more than tol.
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = part.vertices.row(part.faces(f, 0)), b = part.vertices.row(part.faces(f, 1)),
                          c = part.vertices.row(part.faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
    Eigen::Index worst = -1;
    double out = tol;
    for (Eigen::Index v = 0; v < nv; ++v) {
      const double h = n.dot(part.vertices.row(v).transpose() - a);
      if (h > out) {
        out = h;
        worst = v;
      }
    }
    if (worst >= 0)
      fail(what, "not convex: vertex " + std::to_string(worst) + " lies " + num(out) +
                     " mm outside the plane of face " + std::to_string(f) + " (allowed " + num(tol) +
                     " mm); the exact distance queries would measure the hull of its vertices instead (split it "
                     "into convex parts)");
  }
  // Every vertex is on a face, hence on the hull's boundary (a loose vertex would widen the hull).
  std::vector<char> used(static_cast<size_t>(nv), 0);
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) used[static_cast<size_t>(part.faces(f, k))] = 1;
  for (Eigen::Index v = 0; v < nv; ++v)
    if (!used[static_cast<size_t>(v)])
      fail(what, "not its own convex hull: vertex " + std::to_string(v) + " is on no face");
}

namespace detail {

// The steps of HandModel::build, each on the model under construction (a friend of HandModel).
class HandBuilder {
 public:
  static HandModel build(const HandDescription& d) {
    HandModel h;
    h.source_ = d.source;
    h.name_ = d.name;
    add_approach(h, d);
    add_dofs(h, d);
    add_link(h, link(d.palm, "palm", -1, -1), "palm");
    add_chains(h, d);
    index_joints(h);
    tighten_dof_limits(h, d);
    add_self_collision(h, d);
    return h;
  }

 private:
  static void add_approach(HandModel& h, const HandDescription& d) {
    for (int k = 0; k < 3; ++k) {
      check_finite(d.approach_point[k], at("approach.point", static_cast<size_t>(k)));
      check_finite(d.approach_direction[k], at("approach.direction", static_cast<size_t>(k)));
    }
    const Eigen::Vector3d& dir = d.approach_direction;
    if (!(dir.norm() > 1e-12))
      fail("approach.direction",
           "expected a non-zero direction, got [" + num(dir.x()) + ", " + num(dir.y()) + ", " + num(dir.z()) + "]");
    h.approach_point_ = d.approach_point;
    h.approach_ = dir.normalized();
  }

  static void add_dofs(HandModel& h, const HandDescription& d) {
    if (d.dofs.empty()) fail("dofs", "expected at least one DOF");
    for (size_t i = 0; i < d.dofs.size(); ++i) {
      const DofDescription& dd = d.dofs[i];
      const std::string p = at("dofs", i);
      check_name(dd.name, p);
      if (h.dof_index(dd.name) >= 0) fail(join(p, "name"), "DOF name " + quoted(dd.name) + " is used twice");
      if (dd.type != DofType::Rigid && dd.type != DofType::Breakaway) fail(join(p, "type"), "unknown DOF type");
      if (dd.unit != DofUnit::Rad && dd.unit != DofUnit::Mm) fail(join(p, "unit"), "unknown DOF unit");
      check_limits(dd.min, dd.max, p, dd.unit == DofUnit::Mm);
      check_finite(dd.close_velocity, join(p, "close_velocity"));
      DofModel m;
      m.name = dd.name;
      m.type = dd.type;
      m.unit = dd.unit;
      m.min = dd.min;
      m.max = dd.max;
      m.close_velocity = dd.close_velocity;
      h.dofs_.push_back(m);
    }
  }

  static LinkModel link(const LinkDescription& bd, const std::string& path, int chain, int joint) {
    check_name(bd.name, path);
    const int material = static_cast<int>(bd.material);
    if (material < 0 || material >= kNumMaterials)
      fail(join(path, "material"), "material " + std::to_string(material) + " is not a Material");
    const std::string pp = join(path, "parts");
    if (bd.parts.empty()) fail(pp, "expected at least one part");
    for (size_t i = 0; i < bd.parts.size(); ++i)
      check_convex_part(bd.parts[i], at(pp, i) + " (link " + quoted(bd.name) + ", part " + std::to_string(i) + ")");
    LinkModel b;
    b.name = bd.name;
    b.chain = chain;
    b.joint = joint;
    b.material = bd.material;
    b.parts = bd.parts;
    b.mesh = concatenate(b.parts);
    return b;
  }

  static int add_link(HandModel& h, LinkModel b, const std::string& path) {
    if (h.link_index(b.name) >= 0) fail(join(path, "name"), "link name " + quoted(b.name) + " is used twice");
    h.links_.push_back(std::move(b));
    return static_cast<int>(h.links_.size()) - 1;
  }

  static void check_base(const Eigen::Isometry3d& base, const std::string& path) {
    const Eigen::Matrix4d& m = base.matrix();
    const Eigen::Matrix3d r = base.linear();
    const bool rigid = m.allFinite() && m.row(3) == Eigen::RowVector4d(0, 0, 0, 1) &&
                       (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <= 1e-9 &&
                       r.determinant() > 0.0;
    if (!rigid) fail(path, "expected a rigid transform (finite, orthonormal rotation with det +1)");
  }

  // The DH form's fields, as they always were.
  static void dh_fields(const JointDescription& jd, const std::string& jp, JointModel& jm) {
    check_finite(jd.theta_offset, join(jp, "theta_offset"));
    check_finite(jd.d, join(jp, "d"));
    check_finite(jd.a, join(jp, "a"));
    check_finite(jd.alpha, join(jp, "alpha"));
    jm.theta_offset = jd.theta_offset;
    jm.d = jd.d;
    jm.a = jd.a;
    jm.alpha = jd.alpha;
  }

  // The general form's: a rigid origin, a non-zero axis (stored unit), a finite offset.
  static void general_fields(const JointDescription& jd, const std::string& jp, JointModel& jm) {
    check_base(jd.origin, join(jp, "origin"));
    for (int k = 0; k < 3; ++k) check_finite(jd.axis[k], at(join(jp, "axis"), static_cast<size_t>(k)));
    if (!(jd.axis.norm() > 1e-12))
      fail(join(jp, "axis"), "expected a non-zero axis, got [" + num(jd.axis.x()) + ", " + num(jd.axis.y()) + ", " +
                                 num(jd.axis.z()) + "]");
    check_finite(jd.offset, join(jp, "offset"));
    jm.origin = jd.origin;
    jm.axis = jd.axis.normalized();
    jm.offset = jd.offset;
  }

  static JointModel joint(const HandModel& h, const JointDescription& jd, const std::string& jp, int chain) {
    JointModel jm;
    jm.chain = chain;
    jm.dof = h.dof_index(jd.dof);
    if (jm.dof < 0) {
      std::string list;
      for (const DofModel& dm : h.dofs_) list += (list.empty() ? "" : ", ") + quoted(dm.name);
      fail(join(jp, "dof"), "DOF " + quoted(jd.dof) + " is not in dofs: allowed " + list);
    }
    check_finite(jd.ratio, join(jp, "ratio"));
    if (jd.ratio == 0.0) fail(join(jp, "ratio"), "expected a non-zero coupling ratio, got 0");
    jm.ratio = jd.ratio;
    jm.type = jd.type;
    if (jd.type == JointType::DH)
      dh_fields(jd, jp, jm);
    else if (jd.type == JointType::Revolute || jd.type == JointType::Prismatic)
      general_fields(jd, jp, jm);
    else
      fail(join(jp, "type"), "unknown joint type");
    check_limits(jd.min, jd.max, jp, jd.type == JointType::Prismatic);
    jm.min = jd.min;
    jm.max = jd.max;
    return jm;
  }

  // Links in order: the palm (already added), then chain by chain the link after each joint.
  static void add_chains(HandModel& h, const HandDescription& d) {
    if (d.chains.empty()) fail("chains", "expected at least one chain");
    for (size_t c = 0; c < d.chains.size(); ++c) {
      const ChainDescription& cd = d.chains[c];
      const std::string cp = at("chains", c);
      for (const ChainModel& other : h.chains_)
        if (other.name == cd.name) fail(join(cp, "name"), "chain name " + quoted(cd.name) + " is used twice");
      check_base(cd.base, join(cp, "base"));
      ChainModel chain;
      chain.name = cd.name;
      chain.base = cd.base;
      const std::string jsp = join(cp, "joints");
      if (cd.joints.empty()) fail(jsp, "expected at least one joint");
      for (size_t k = 0; k < cd.joints.size(); ++k) {
        const std::string jp = at(jsp, k);
        JointModel jm = joint(h, cd.joints[k], jp, static_cast<int>(c));
        // Default names are the chain's name and the joint's place in it, counted from 1.
        jm.name = cd.joints[k].name.empty() ? cd.name + "_joint" + std::to_string(k + 1) : cd.joints[k].name;
        if (h.joint_index(jm.name) >= 0)
          fail(join(jp, "name"), "joint name " + quoted(jm.name) + " is used twice" +
                                     (cd.joints[k].name.empty() ? " (the default name of this joint)" : ""));
        const int j = static_cast<int>(h.joints_.size());
        chain.joints.push_back(j);
        const std::string lp = join(jp, "link");
        chain.links.push_back(add_link(h, link(cd.joints[k].link, lp, static_cast<int>(c), j), lp));
        h.joints_.push_back(jm);
      }
      h.chains_.push_back(std::move(chain));
    }
  }

  // Per DOF the joints it drives, and each joint's fixed twist for link_poses (the model never
  // changes after building).
  static void index_joints(HandModel& h) {
    h.dof_joints_.assign(h.dofs_.size(), {});
    for (const JointModel& jm : h.joints_) h.alpha_cs_.emplace_back(std::cos(jm.alpha), std::sin(jm.alpha));
    for (size_t j = 0; j < h.joints_.size(); ++j) h.dof_joints_[h.joints_[j].dof].push_back(static_cast<int>(j));
  }

  // DOF limits: the tightest of the DOF's own range and each joint's range / ratio (§1.2).
  static void tighten_dof_limits(HandModel& h, const HandDescription& d) {
    for (size_t i = 0; i < h.dofs_.size(); ++i) {
      const std::string p = at("dofs", i);
      DofModel& dm = h.dofs_[i];
      if (h.dof_joints_[i].empty()) fail(p, "DOF " + quoted(dm.name) + " is driven by no joint: every DOF needs one");
      for (int j : h.dof_joints_[i]) {
        const JointModel& jm = h.joints_[j];
        double lo = jm.min / jm.ratio, hi = jm.max / jm.ratio;
        if (lo > hi) std::swap(lo, hi);
        dm.min = std::max(dm.min, lo);
        dm.max = std::min(dm.max, hi);
      }
      if (dm.min > dm.max) {
        const DofDescription& dd = d.dofs[i];
        fail(p, "DOF " + quoted(dm.name) + " has no range left: its own limits " +
                    shown_range(dd.min, dd.max, dd.unit == DofUnit::Mm) +
                    " and its joints' limits / ratio do not overlap");
      }
    }
  }

  // The rule's default for one pair (a < b).
  static bool rule_says(const HandModel& h, SelfCollisionRule rule, int a, int b) {
    if (rule == SelfCollisionRule::None) return false;
    if (rule == SelfCollisionRule::All) return true;
    // §1.8: palm vs link 0 of each chain off; links of one chain off; everything else on.
    const LinkModel &A = h.links_[a], &B = h.links_[b];
    if (A.chain < 0 && h.chains_[B.chain].links.front() == b) return false;
    if (A.chain >= 0 && A.chain == B.chain) return false;
    return true;
  }

  // Self-collision: the rule for every pair, then the listed exceptions (disable first, then enable).
  static void add_self_collision(HandModel& h, const HandDescription& d) {
    const SelfCollisionDescription& sc = d.self_collision;
    if (sc.rule != SelfCollisionRule::GraspIt && sc.rule != SelfCollisionRule::All &&
        sc.rule != SelfCollisionRule::None)
      fail("self_collision.rule", "unknown rule");
    const int nb = h.num_links();
    h.collide_matrix_.assign(static_cast<size_t>(nb) * nb, 0);
    auto set = [&](int a, int b, bool on) {
      h.collide_matrix_[static_cast<size_t>(a) * nb + b] = on;
      h.collide_matrix_[static_cast<size_t>(b) * nb + a] = on;
    };
    for (int a = 0; a < nb; ++a)
      for (int b = a + 1; b < nb; ++b) set(a, b, rule_says(h, sc.rule, a, b));
    std::set<std::pair<int, int>> listed;
    for (int pass = 0; pass < 2; ++pass) {
      const auto& list = pass == 0 ? sc.disable : sc.enable;
      const std::string lp = pass == 0 ? "self_collision.disable" : "self_collision.enable";
      for (size_t i = 0; i < list.size(); ++i) {
        const std::string pp = at(lp, i);
        const std::string shown = "[" + quoted(list[i].first) + ", " + quoted(list[i].second) + "]";
        const std::string names[2] = {list[i].first, list[i].second};
        int ids[2];
        for (size_t k = 0; k < 2; ++k) {
          ids[k] = h.link_index(names[k]);
          if (ids[k] < 0) fail(at(pp, k), "link " + quoted(names[k]) + " is not a link of this hand");
        }
        if (ids[0] == ids[1]) fail(pp, "expected two different links, got " + shown);
        if (!listed.insert(std::minmax(ids[0], ids[1])).second)
          fail(pp, "pair " + shown + " is listed twice in enable/disable");
        set(ids[0], ids[1], pass == 1);
      }
    }
    for (int a = 0; a < nb; ++a)
      for (int b = a + 1; b < nb; ++b)
        if (h.collide_matrix_[static_cast<size_t>(a) * nb + b]) h.self_pairs_.emplace_back(a, b);
  }
};

}  // namespace detail

HandModel HandModel::build(const HandDescription& description) { return detail::HandBuilder::build(description); }

}  // namespace sqgrasp
