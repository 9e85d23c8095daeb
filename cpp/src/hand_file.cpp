// Reading hand files (JSON) into a HandDescription, which HandModel::build (hand_builder.cpp) turns
// into the model: every field is checked and every error names the field by its path in the file
// ("chains[1].joints[0].a: expected a number, got \"x\""). Angles are in degrees in the file (fields
// ending in _deg) and radians in the description; lengths are mm in both. This file checks the file's
// own rules (types, known fields, units, written ranges, the version a field needs); the builder
// checks the hand. Version 2 adds general (URDF-style) revolute and prismatic joints, joint names,
// DOFs in mm, 3x4 matrix transform steps and mesh parts; a version 1 file using them is refused by
// name, so an old reader's file can never mean something else to a new one.
#include "sqgrasp/hand.hpp"
#include "sqgrasp/hand_builder.hpp"
#include "sqgrasp/primitives.hpp"

#include "detail/embedded_hands.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <dlfcn.h>
#include <link.h>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <sys/stat.h>
#include <unistd.h>

namespace sqgrasp {

namespace {
using json = nlohmann::json;
constexpr double kDeg = 3.14159265358979323846 / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string join(const std::string& path, const std::string& key) { return path.empty() ? key : path + "." + key; }
std::string at(const std::string& path, size_t i) { return path + "[" + std::to_string(i) + "]"; }

// A short rendering of a JSON value for error messages.
std::string shown(const json& j) {
  std::string s = j.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::invalid_argument(path + ": " + what);
}

// The file's format version (1 when it names none): fields new in version 2 need it said.
struct Version {
  int number = 1;
  void need_2(const std::string& path) const {
    if (number < 2)
      fail(path, "this field needs \"version\": 2 at the top of the file (this file is version " +
                     std::to_string(number) + ")");
  }
};

// Keys every object may carry for people (ignored); everything else must be known, so that a typo
// ("theta_ofset_deg") is an error instead of a silently missing value.
bool is_note(const std::string& key) {
  return key == "comment" || key == "description" || (!key.empty() && key[0] == '_');
}

void only_keys(const json& obj, const std::string& path, std::initializer_list<const char*> allowed) {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (is_note(it.key())) continue;
    bool ok = false;
    for (const char* a : allowed) ok = ok || it.key() == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      fail(join(path, it.key()), "unknown field: allowed " + list);
    }
  }
}

const json& object(const json& j, const std::string& path) {
  if (!j.is_object()) fail(path, "expected an object, got " + shown(j));
  return j;
}

const json& array(const json& j, const std::string& path) {
  if (!j.is_array()) fail(path, "expected an array, got " + shown(j));
  return j;
}

const json& member(const json& obj, const std::string& path, const char* key) {
  auto it = obj.find(key);
  if (it == obj.end()) fail(join(path, key), "missing required field");
  return *it;
}

double number(const json& j, const std::string& path) {
  if (!j.is_number()) fail(path, "expected a number, got " + shown(j));
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(path, "expected a finite number, got " + shown(j));
  return v;
}

int integer(const json& j, const std::string& path) {
  if (!j.is_number_integer() && !(j.is_number() && std::floor(j.get<double>()) == j.get<double>()))
    fail(path, "expected an integer, got " + shown(j));
  const double v = j.get<double>();
  if (std::abs(v) > 1e9) fail(path, "integer " + shown(j) + " is out of range");
  return static_cast<int>(v);
}

std::string string(const json& j, const std::string& path) {
  if (!j.is_string()) fail(path, "expected a string, got " + shown(j));
  return j.get<std::string>();
}

template <int N>
Eigen::Matrix<double, N, 1> vec(const json& j, const std::string& path) {
  if (!j.is_array() || j.size() != N)
    fail(path, "expected an array of " + std::to_string(N) + " numbers, got " + shown(j));
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v[i] = number(j[static_cast<size_t>(i)], at(path, static_cast<size_t>(i)));
  return v;
}

double number_field(const json& obj, const std::string& path, const char* key) {
  return number(member(obj, path, key), join(path, key));
}

// [lo, hi] with lo < hi; null stands for an open end when `open_ok`.
std::pair<double, double> range(const json& j, const std::string& path, bool open_ok) {
  if (!j.is_array() || j.size() != 2) fail(path, "expected [lo, hi], got " + shown(j));
  double r[2];
  for (size_t i = 0; i < 2; ++i) {
    if (open_ok && j[i].is_null()) {
      r[i] = i == 0 ? -kInf : kInf;
    } else {
      r[i] = number(j[i], at(path, i));
    }
  }
  if (!(r[0] < r[1])) fail(path, "expected lo < hi, got " + shown(j));
  return {r[0], r[1]};
}

int axis_index(const json& j, const std::string& path) {
  const std::string a = string(j, path);
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  fail(path, "axis \"" + a + "\" is unknown: allowed \"x\", \"y\", \"z\"");
}

// Rethrows a geometry builder's complaint with the part's path in front.
template <class F>
TriangleMesh built(const std::string& path, F&& f) {
  try {
    return f();
  } catch (const std::invalid_argument& e) {
    fail(path, e.what());
  }
}

// A part given as its triangles (version 2): vertices mm in the link frame, faces index triples into
// them. Whether it is closed, outward and convex is the builder's check, as for every part.
TriangleMesh parse_mesh_part(const json& j, const std::string& path) {
  only_keys(j, path, {"type", "vertices", "faces"});
  const std::string vpath = join(path, "vertices"), fpath = join(path, "faces");
  const json& vj = array(member(j, path, "vertices"), vpath);
  const json& fj = array(member(j, path, "faces"), fpath);
  TriangleMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(vj.size()), 3);
  for (size_t i = 0; i < vj.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = vec<3>(vj[i], at(vpath, i));
  m.faces.resize(static_cast<Eigen::Index>(fj.size()), 3);
  for (size_t f = 0; f < fj.size(); ++f) {
    const std::string face = at(fpath, f);
    if (!fj[f].is_array() || fj[f].size() != 3) fail(face, "expected 3 vertex indices, got " + shown(fj[f]));
    for (size_t k = 0; k < 3; ++k) {
      const int v = integer(fj[f][k], at(face, k));
      if (v < 0 || static_cast<size_t>(v) >= vj.size())
        fail(at(face, k), "vertex index " + std::to_string(v) + " is out of range: allowed 0 <= index < " +
                              std::to_string(vj.size()));
      m.faces(static_cast<Eigen::Index>(f), static_cast<Eigen::Index>(k)) = v;
    }
  }
  return m;
}

TriangleMesh parse_part(const json& j, const std::string& path, const Version& version) {
  object(j, path);
  const std::string type = string(member(j, path, "type"), join(path, "type"));
  if (type == "mesh") {
    version.need_2(join(path, "type"));
    return parse_mesh_part(j, path);
  }
  if (type == "box") {
    only_keys(j, path, {"type", "min", "max"});
    const Eigen::Vector3d lo = vec<3>(member(j, path, "min"), join(path, "min"));
    const Eigen::Vector3d hi = vec<3>(member(j, path, "max"), join(path, "max"));
    return built(path, [&] { return box_mesh(lo, hi); });
  }
  if (type == "prism") {
    only_keys(j, path, {"type", "axis", "polygon", "range"});
    const int axis = axis_index(member(j, path, "axis"), join(path, "axis"));
    const std::string ppath = join(path, "polygon");
    const json& pj = array(member(j, path, "polygon"), ppath);
    Polygon2 poly;
    for (size_t i = 0; i < pj.size(); ++i) poly.push_back(vec<2>(pj[i], at(ppath, i)));
    const auto r = range(member(j, path, "range"), join(path, "range"), false);
    return built(ppath, [&] { return prism_mesh(axis, poly, r.first, r.second); });
  }
  if (type == "cylinder") {
    // A regular polygon prism, optionally clipped to a box ("clip": {"y": [-26.5, 26.5]}, null for an
    // open end): cut cylinders and half-cylinder caps stay single convex pieces.
    only_keys(j, path, {"type", "axis", "center", "radius", "segments", "range", "clip"});
    const int axis = axis_index(member(j, path, "axis"), join(path, "axis"));
    const Eigen::Vector2d center = vec<2>(member(j, path, "center"), join(path, "center"));
    const double radius = number_field(j, path, "radius");
    const int segments = integer(member(j, path, "segments"), join(path, "segments"));
    auto r = range(member(j, path, "range"), join(path, "range"), false);
    double box[3][2] = {{-kInf, kInf}, {-kInf, kInf}, {-kInf, kInf}};
    if (j.contains("clip")) {
      const std::string cpath = join(path, "clip");
      const json& cj = object(j["clip"], cpath);
      only_keys(cj, cpath, {"x", "y", "z"});
      for (int k = 0; k < 3; ++k) {
        const char key[2] = {"xyz"[k], 0};
        if (!cj.contains(key)) continue;
        const auto c = range(cj[key], join(cpath, key), true);
        box[k][0] = c.first;
        box[k][1] = c.second;
      }
    }
    r.first = std::max(r.first, box[axis][0]);
    r.second = std::min(r.second, box[axis][1]);
    const int iu = (axis + 1) % 3, iv = (axis + 2) % 3;
    return built(path, [&] {
      const Polygon2 p =
          clip_polygon(regular_polygon(center, radius, segments), box[iu][0], box[iu][1], box[iv][0], box[iv][1]);
      if (p.size() < 3) throw std::invalid_argument("clip leaves nothing of the cylinder");
      return prism_mesh(axis, p, r.first, r.second);
    });
  }
  fail(join(path, "type"),
       "part type \"" + type + "\" is unknown: allowed \"box\", \"prism\", \"cylinder\", \"mesh\" (version 2)");
}

std::vector<TriangleMesh> parse_parts(const json& j, const std::string& path, const Version& version) {
  array(j, path);
  if (j.empty()) fail(path, "expected at least one part");
  std::vector<TriangleMesh> parts;
  for (size_t i = 0; i < j.size(); ++i) parts.push_back(parse_part(j[i], at(path, i), version));
  return parts;
}

using Shapes = std::map<std::string, std::vector<TriangleMesh>>;

LinkDescription parse_link(const json& j, const std::string& path, const Shapes& shapes, const Version& version) {
  object(j, path);
  only_keys(j, path, {"name", "material", "shape", "parts"});
  LinkDescription b;
  b.name = string(member(j, path, "name"), join(path, "name"));
  const std::string mpath = join(path, "material");
  try {
    b.material = material_from_name(string(member(j, path, "material"), mpath));
  } catch (const std::invalid_argument& e) {
    if (std::string(e.what()).rfind(mpath, 0) == 0) throw;
    fail(mpath, e.what());
  }
  const bool has_shape = j.contains("shape"), has_parts = j.contains("parts");
  if (has_shape == has_parts) fail(path, "expected exactly one of \"shape\" (a name from shapes) and \"parts\"");
  if (has_shape) {
    const std::string name = string(j["shape"], join(path, "shape"));
    auto it = shapes.find(name);
    if (it == shapes.end()) {
      std::string list;
      for (const auto& kv : shapes) list += std::string(list.empty() ? "" : ", ") + "\"" + kv.first + "\"";
      fail(join(path, "shape"),
           "shape \"" + name + "\" is not defined in shapes: allowed " + (list.empty() ? "(none)" : list));
    }
    b.parts = it->second;
  } else {
    b.parts = parse_parts(j["parts"], join(path, "parts"), version);
  }
  return b;
}

// {"matrix": [[r00, r01, r02, tx], [r10, ...], [r20, ...]]} (version 2): a rigid transform written
// out, t in mm. Checked rigid here, to 1e-9, so that the step at fault is named (the builder only
// sees the product of a chain's steps).
Eigen::Isometry3d parse_matrix_step(const json& s, const std::string& spath) {
  only_keys(s, spath, {"matrix"});
  const std::string mpath = join(spath, "matrix");
  const json& mj = s["matrix"];
  if (!mj.is_array() || mj.size() != 3) fail(mpath, "expected 3 rows of 4 numbers (3x4, row-major), got " + shown(mj));
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (size_t r = 0; r < 3; ++r) {
    const Eigen::Vector4d row = vec<4>(mj[r], at(mpath, r));
    t.matrix().block<1, 4>(static_cast<Eigen::Index>(r), 0) = row.transpose();
  }
  const Eigen::Matrix3d rot = t.linear();
  const double err = (rot.transpose() * rot - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (!(err <= 1e-9) || !(rot.determinant() > 0.0)) {
    std::ostringstream m;
    m << "expected a rigid transform: its 3x3 rotation has |R^T R - I| = " << err << " (allowed 1e-9) and det "
      << rot.determinant() << " (allowed +1)";
    fail(mpath, m.str());
  }
  return t;
}

// A chain's base or a joint's origin: steps applied left to right, each multiplied on the right (§1.1).
Eigen::Isometry3d parse_base(const json& j, const std::string& path, const Version& version) {
  array(j, path);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string spath = at(path, i);
    const json& s = object(j[i], spath);
    if (s.contains("matrix")) {
      version.need_2(join(spath, "matrix"));
      t = t * parse_matrix_step(s, spath);
    } else if (s.contains("translate")) {
      only_keys(s, spath, {"translate"});
      t.translate(vec<3>(s["translate"], join(spath, "translate")));
    } else if (s.contains("rotate_deg")) {
      only_keys(s, spath, {"rotate_deg", "axis"});
      const double angle = number(s["rotate_deg"], join(spath, "rotate_deg")) * kDeg;
      const std::string apath = join(spath, "axis");
      const json& aj = member(s, spath, "axis");
      Eigen::Vector3d axis = Eigen::Vector3d::Zero();
      if (aj.is_string()) {
        axis[axis_index(aj, apath)] = 1.0;
      } else {
        axis = vec<3>(aj, apath);
        if (!(axis.norm() > 1e-12)) fail(apath, "expected a non-zero axis, got " + shown(aj));
        axis.normalize();
      }
      t.rotate(Eigen::AngleAxisd(angle, axis));
    } else {
      fail(spath,
           "expected {\"translate\": [x, y, z]}, {\"rotate_deg\": angle, \"axis\": \"x\"|\"y\"|\"z\"|[x, y, z]} or "
           "{\"matrix\": [[r00, r01, r02, tx], [r10, r11, r12, ty], [r20, r21, r22, tz]]} (version 2), got " +
               shown(s));
    }
  }
  return t;
}

std::pair<double, double> limits_deg(const json& obj, const std::string& path) {
  const double lo = number_field(obj, path, "min_deg"), hi = number_field(obj, path, "max_deg");
  if (lo > hi) {
    std::ostringstream s;
    s << "min_deg = " << lo << " > max_deg = " << hi << ": allowed min_deg <= max_deg";
    fail(path, s.str());
  }
  return {lo * kDeg, hi * kDeg};
}

// Limits in mm ("min", "max"): a mm DOF's and a prismatic joint's.
std::pair<double, double> limits_mm(const json& obj, const std::string& path) {
  const double lo = number_field(obj, path, "min"), hi = number_field(obj, path, "max");
  if (lo > hi) {
    std::ostringstream s;
    s << "min = " << lo << " > max = " << hi << " mm: allowed min <= max";
    fail(path, s.str());
  }
  return {lo, hi};
}

// A field that belongs to the other unit (min_deg on a mm DOF, min on a prismatic joint's revolute
// twin, ...) gets its own message: "unknown field" would not say why.
void refuse_other_unit(const json& obj, const std::string& path, std::initializer_list<const char*> keys,
                       const std::string& why) {
  for (const char* k : keys)
    if (obj.contains(k)) fail(join(path, k), why);
}

// The file's header: format, version, units, name, approach.
void read_header(const json& root, HandDescription& d, Version& version) {
  object(root, "(file)");
  only_keys(root, "",
            {"format", "version", "name", "units", "approach", "dofs", "shapes", "palm", "chains", "self_collision"});
  if (root.contains("format") && string(root["format"], "format") != "sqgrasp-hand")
    fail("format", "expected \"sqgrasp-hand\", got " + shown(root["format"]));
  if (root.contains("version")) {
    version.number = integer(root["version"], "version");
    if (version.number != 1 && version.number != 2)
      fail("version", "version " + shown(root["version"]) + " is not supported: allowed 1, 2");
  }
  if (root.contains("units")) {
    const json& u = object(root["units"], "units");
    only_keys(u, "units", {"length", "angle"});
    if (u.contains("length") && string(u["length"], "units.length") != "mm")
      fail("units.length", "expected \"mm\", got " + shown(u["length"]));
    if (u.contains("angle") && string(u["angle"], "units.angle") != "deg")
      fail("units.angle", "expected \"deg\", got " + shown(u["angle"]));
  }
  d.name = string(member(root, "", "name"), "name");
  if (root.contains("approach")) {
    const json& a = object(root["approach"], "approach");
    only_keys(a, "approach", {"point", "direction"});
    d.approach_point = vec<3>(member(a, "approach", "point"), "approach.point");
    d.approach_direction = vec<3>(member(a, "approach", "direction"), "approach.direction");
  }
}

void read_dofs(const json& root, HandDescription& d, const Version& version) {
  const json& dj = array(member(root, "", "dofs"), "dofs");
  for (size_t i = 0; i < dj.size(); ++i) {
    const std::string p = at("dofs", i);
    object(dj[i], p);
    DofDescription dof;
    if (dj[i].contains("unit")) {
      version.need_2(join(p, "unit"));
      const std::string unit = string(dj[i]["unit"], join(p, "unit"));
      if (unit == "mm")
        dof.unit = DofUnit::Mm;
      else if (unit != "deg")
        fail(join(p, "unit"), "DOF unit \"" + unit + "\" is unknown: allowed \"deg\", \"mm\"");
    }
    const bool mm = dof.unit == DofUnit::Mm;
    if (mm)
      refuse_other_unit(dj[i], p, {"min_deg", "max_deg"},
                        "a DOF with \"unit\": \"mm\" has its limits in \"min\" and \"max\" (mm)");
    else
      refuse_other_unit(dj[i], p, {"min", "max"},
                        "\"min\" and \"max\" (mm) are for a DOF with \"unit\": \"mm\"; this DOF is in degrees "
                        "(\"min_deg\", \"max_deg\")");
    if (mm)
      only_keys(dj[i], p, {"name", "type", "unit", "min", "max", "close_velocity"});
    else
      only_keys(dj[i], p, {"name", "type", "unit", "min_deg", "max_deg", "close_velocity"});
    dof.name = string(member(dj[i], p, "name"), join(p, "name"));
    const std::string type = string(member(dj[i], p, "type"), join(p, "type"));
    if (type == "rigid") {
      dof.type = DofType::Rigid;
    } else if (type == "breakaway") {
      dof.type = DofType::Breakaway;
    } else {
      fail(join(p, "type"), "DOF type \"" + type + "\" is unknown: allowed \"rigid\", \"breakaway\"");
    }
    const auto lim = mm ? limits_mm(dj[i], p) : limits_deg(dj[i], p);
    dof.min = lim.first;
    dof.max = lim.second;
    dof.close_velocity = number_field(dj[i], p, "close_velocity");
    d.dofs.push_back(dof);
  }
}

// Named shapes that several links share (the three fingers' links).
Shapes read_shapes(const json& root, const Version& version) {
  Shapes shapes;
  if (root.contains("shapes")) {
    const json& sj = object(root["shapes"], "shapes");
    for (auto it = sj.begin(); it != sj.end(); ++it) {
      if (is_note(it.key())) continue;
      shapes[it.key()] = parse_parts(it.value(), join("shapes", it.key()), version);
    }
  }
  return shapes;
}

// A joint's optional name (version 2); empty leaves the builder's default.
std::string joint_name(const json& j, const std::string& jp, const Version& version) {
  if (!j.contains("name")) return {};
  version.need_2(join(jp, "name"));
  const std::string name = string(j["name"], join(jp, "name"));
  if (name.empty()) fail(join(jp, "name"), "expected a non-empty name (leave it out for the default)");
  return name;
}

// The general form (version 2), chosen by "type": origin steps, axis, offset and limits in the joint's
// unit (degrees for revolute, mm for prismatic).
JointDescription read_general_joint(const json& j, const std::string& jp, const Shapes& shapes,
                                    const Version& version) {
  version.need_2(join(jp, "type"));
  JointDescription jd;
  const std::string type = string(j["type"], join(jp, "type"));
  if (type == "revolute") {
    jd.type = JointType::Revolute;
    refuse_other_unit(j, jp, {"min", "max", "offset"},
                      "a revolute joint's limits and offset are in degrees: \"min_deg\", \"max_deg\", \"offset_deg\"");
    only_keys(j, jp, {"name", "type", "origin", "axis", "dof", "ratio", "offset_deg", "min_deg", "max_deg", "link"});
  } else if (type == "prismatic") {
    jd.type = JointType::Prismatic;
    refuse_other_unit(j, jp, {"min_deg", "max_deg", "offset_deg"},
                      "a prismatic joint's limits and offset are in mm: \"min\", \"max\", \"offset\"");
    only_keys(j, jp, {"name", "type", "origin", "axis", "dof", "ratio", "offset", "min", "max", "link"});
  } else {
    fail(join(jp, "type"), "joint type \"" + type + "\" is unknown: allowed \"revolute\", \"prismatic\"");
  }
  const bool prismatic = jd.type == JointType::Prismatic;
  jd.name = joint_name(j, jp, version);
  if (j.contains("origin")) jd.origin = parse_base(j["origin"], join(jp, "origin"), version);
  jd.axis = vec<3>(member(j, jp, "axis"), join(jp, "axis"));
  jd.dof = string(member(j, jp, "dof"), join(jp, "dof"));
  jd.ratio = j.contains("ratio") ? number(j["ratio"], join(jp, "ratio")) : 1.0;
  if (prismatic)
    jd.offset = j.contains("offset") ? number(j["offset"], join(jp, "offset")) : 0.0;
  else
    jd.offset = j.contains("offset_deg") ? number(j["offset_deg"], join(jp, "offset_deg")) * kDeg : 0.0;
  const auto lim = prismatic ? limits_mm(j, jp) : limits_deg(j, jp);
  jd.min = lim.first;
  jd.max = lim.second;
  jd.link = parse_link(member(j, jp, "link"), join(jp, "link"), shapes, version);
  return jd;
}

JointDescription read_joint(const json& j, const std::string& jp, const Shapes& shapes, const Version& version) {
  object(j, jp);
  if (j.contains("type")) return read_general_joint(j, jp, shapes, version);
  only_keys(j, jp, {"name", "dof", "ratio", "theta_offset_deg", "d", "a", "alpha_deg", "min_deg", "max_deg", "link"});
  JointDescription jd;
  jd.name = joint_name(j, jp, version);
  jd.dof = string(member(j, jp, "dof"), join(jp, "dof"));
  jd.ratio = j.contains("ratio") ? number(j["ratio"], join(jp, "ratio")) : 1.0;
  jd.theta_offset = number_field(j, jp, "theta_offset_deg") * kDeg;
  jd.d = number_field(j, jp, "d");
  jd.a = number_field(j, jp, "a");
  jd.alpha = number_field(j, jp, "alpha_deg") * kDeg;
  const auto lim = limits_deg(j, jp);
  jd.min = lim.first;
  jd.max = lim.second;
  jd.link = parse_link(member(j, jp, "link"), join(jp, "link"), shapes, version);
  return jd;
}

void read_chains(const json& root, const Shapes& shapes, HandDescription& d, const Version& version) {
  const json& cj = array(member(root, "", "chains"), "chains");
  for (size_t c = 0; c < cj.size(); ++c) {
    const std::string cp = at("chains", c);
    object(cj[c], cp);
    only_keys(cj[c], cp, {"name", "base", "joints"});
    ChainDescription chain;
    chain.name = string(member(cj[c], cp, "name"), join(cp, "name"));
    chain.base = parse_base(member(cj[c], cp, "base"), join(cp, "base"), version);
    const std::string jsp = join(cp, "joints");
    const json& jj = array(member(cj[c], cp, "joints"), jsp);
    for (size_t k = 0; k < jj.size(); ++k) chain.joints.push_back(read_joint(jj[k], at(jsp, k), shapes, version));
    d.chains.push_back(std::move(chain));
  }
}

// Self-collision: a rule for the defaults, then explicit pairs by link name.
void read_self_collision(const json& root, SelfCollisionDescription& out) {
  if (!root.contains("self_collision")) return;
  const json& sc = object(root["self_collision"], "self_collision");
  only_keys(sc, "self_collision", {"rule", "enable", "disable"});
  if (sc.contains("rule")) {
    const std::string rule = string(sc["rule"], "self_collision.rule");
    if (rule == "graspit") {
      out.rule = SelfCollisionRule::GraspIt;
    } else if (rule == "all") {
      out.rule = SelfCollisionRule::All;
    } else if (rule == "none") {
      out.rule = SelfCollisionRule::None;
    } else {
      fail("self_collision.rule", "rule \"" + rule + "\" is unknown: allowed \"graspit\", \"all\", \"none\"");
    }
  }
  for (int pass = 0; pass < 2; ++pass) {
    const char* key = pass == 0 ? "disable" : "enable";
    if (!sc.contains(key)) continue;
    const std::string lp = join("self_collision", key);
    const json& list = array(sc[key], lp);
    auto& pairs = pass == 0 ? out.disable : out.enable;
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string pp = at(lp, i);
      if (!list[i].is_array() || list[i].size() != 2) fail(pp, "expected a pair of link names, got " + shown(list[i]));
      pairs.emplace_back(string(list[i][0], at(pp, 0)), string(list[i][1], at(pp, 1)));
    }
  }
}

bool file_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

bool dir_exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}
}  // namespace

HandDescription hand_description_from_json_text(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(source + ": invalid JSON: " + e.what());
  }
  try {
    HandDescription d;
    d.source = source;
    Version version;
    read_header(root, d, version);
    read_dofs(root, d, version);
    const Shapes shapes = read_shapes(root, version);
    d.palm = parse_link(member(root, "", "palm"), "palm", shapes, version);
    read_chains(root, shapes, d, version);
    read_self_collision(root, d.self_collision);
    return d;
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(e.what()) + " (in " + source + ")");
  } catch (const json::exception& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
}

HandModel HandModel::from_json_text(const std::string& text, const std::string& source) {
  const HandDescription d = hand_description_from_json_text(text, source);
  try {
    return build(d);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(e.what()) + " (in " + source + ")");
  }
}

HandModel HandModel::load(const std::string& path) {
  if (!file_exists(path)) throw std::invalid_argument("path = \"" + path + "\" is not a readable file");
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("path = \"" + path + "\" cannot be opened");
  std::stringstream buf;
  buf << in.rdbuf();
  return from_json_text(buf.str(), path);
}

namespace {
// The override: a folder searched before anything shipped. Unset and empty mean no override.
std::string hands_dir_from_env() {
  const char* v = std::getenv(HandModel::kHandsDirEnv);
  return v == nullptr ? std::string() : std::string(v);
}

// The shipped hand folder relative to the binary that holds this code: the installed shared
// library (lib/libsqgrasp.so -> ../share/sqgrasp/hands), the Python module (sqgrasp/_core.so ->
// data/hands) or, for a static link, the program. Found from the running binary, never from a path
// compiled in, so a moved prefix still finds its own files and never those of the source tree.
std::string hands_dir_beside_binary() {
  Dl_info info{};
  link_map* map = nullptr;
  if (::dladdr1(reinterpret_cast<void*>(&hands_dir_from_env), &info, reinterpret_cast<void**>(&map), RTLD_DL_LINKMAP) ==
          0 ||
      map == nullptr)
    return {};
  // The main program has an empty name in its link map (dladdr would give argv[0], perhaps relative
  // to a directory the program has left); /proc has its real path.
  std::string binary = map->l_name[0] == '\0' ? "/proc/self/exe" : map->l_name;
  char resolved[PATH_MAX];
  if (::realpath(binary.c_str(), resolved) == nullptr) return {};
  binary = resolved;
  const std::string dir = binary.substr(0, binary.rfind('/') + 1) + SQGRASP_HANDS_DIR_FROM_BINARY;
  // Without the "lib/.." when the folder is there; as computed (for the error message) when not.
  return ::realpath(dir.c_str(), resolved) != nullptr ? std::string(resolved) : dir;
}
}  // namespace

std::string HandModel::default_hands_dir() {
  const std::string env = hands_dir_from_env();
  if (!env.empty() && dir_exists(env)) return env;
  const std::string shipped = hands_dir_beside_binary();
  if (!shipped.empty() && dir_exists(shipped)) return shipped;
  throw std::runtime_error(std::string("no hand files found: ") + HandModel::kHandsDirEnv + " = " +
                           (env.empty() ? "(unset)" : "\"" + env + "\" (not a folder)") + ", and the shipped folder " +
                           (shipped.empty() ? "(binary not found)" : "\"" + shipped + "\"") + " does not exist; set " +
                           HandModel::kHandsDirEnv + " to a folder of hand files");
}

HandModel HandModel::barrett() {
  // An override folder is searched first, like a search path: when it holds no barrett.json the
  // embedded copy is used (it is the same Barrett hand), but a barrett.json that is there and bad
  // is an error, never silently replaced.
  const std::string env = hands_dir_from_env();
  if (!env.empty() && file_exists(env + "/barrett.json")) return load(env + "/barrett.json");
  const std::string_view text = detail::embedded_barrett_json();
  return from_json_text(std::string(text), kEmbeddedBarrettSource);
}

}  // namespace sqgrasp
