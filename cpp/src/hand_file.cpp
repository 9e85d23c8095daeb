// Reading hand files (JSON) into a HandDescription, which HandModel::build (hand_builder.cpp) turns
// into the model: every field is checked and every error names the field by its path in the file
// ("chains[1].joints[0].a: expected a number, got \"x\""). Angles are in degrees in the file (fields
// ending in _deg) and radians in the description; lengths are mm in both. This file checks the file's
// own rules (types, known fields, units, written ranges); the builder checks the hand.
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

TriangleMesh parse_part(const json& j, const std::string& path) {
  object(j, path);
  const std::string type = string(member(j, path, "type"), join(path, "type"));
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
  fail(join(path, "type"), "part type \"" + type + "\" is unknown: allowed \"box\", \"prism\", \"cylinder\"");
}

std::vector<TriangleMesh> parse_parts(const json& j, const std::string& path) {
  array(j, path);
  if (j.empty()) fail(path, "expected at least one part");
  std::vector<TriangleMesh> parts;
  for (size_t i = 0; i < j.size(); ++i) parts.push_back(parse_part(j[i], at(path, i)));
  return parts;
}

using Shapes = std::map<std::string, std::vector<TriangleMesh>>;

LinkDescription parse_link(const json& j, const std::string& path, const Shapes& shapes) {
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
    b.parts = parse_parts(j["parts"], join(path, "parts"));
  }
  return b;
}

// A chain's base: steps applied left to right, each multiplied on the right (§1.1).
Eigen::Isometry3d parse_base(const json& j, const std::string& path) {
  array(j, path);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (size_t i = 0; i < j.size(); ++i) {
    const std::string spath = at(path, i);
    const json& s = object(j[i], spath);
    if (s.contains("translate")) {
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
           "expected {\"translate\": [x, y, z]} or {\"rotate_deg\": angle, \"axis\": \"x\"|\"y\"|\"z\"|[x, y, z]}, "
           "got " +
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

// The file's header: format, version, units, name, approach.
void read_header(const json& root, HandDescription& d) {
  object(root, "(file)");
  only_keys(root, "",
            {"format", "version", "name", "units", "approach", "dofs", "shapes", "palm", "chains", "self_collision"});
  if (root.contains("format") && string(root["format"], "format") != "sqgrasp-hand")
    fail("format", "expected \"sqgrasp-hand\", got " + shown(root["format"]));
  if (root.contains("version") && integer(root["version"], "version") != 1)
    fail("version", "version " + shown(root["version"]) + " is not supported: allowed 1");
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

void read_dofs(const json& root, HandDescription& d) {
  const json& dj = array(member(root, "", "dofs"), "dofs");
  for (size_t i = 0; i < dj.size(); ++i) {
    const std::string p = at("dofs", i);
    object(dj[i], p);
    only_keys(dj[i], p, {"name", "type", "min_deg", "max_deg", "close_velocity"});
    DofDescription dof;
    dof.name = string(member(dj[i], p, "name"), join(p, "name"));
    const std::string type = string(member(dj[i], p, "type"), join(p, "type"));
    if (type == "rigid") {
      dof.type = DofType::Rigid;
    } else if (type == "breakaway") {
      dof.type = DofType::Breakaway;
    } else {
      fail(join(p, "type"), "DOF type \"" + type + "\" is unknown: allowed \"rigid\", \"breakaway\"");
    }
    const auto lim = limits_deg(dj[i], p);
    dof.min = lim.first;
    dof.max = lim.second;
    dof.close_velocity = number_field(dj[i], p, "close_velocity");
    d.dofs.push_back(dof);
  }
}

// Named shapes that several links share (the three fingers' links).
Shapes read_shapes(const json& root) {
  Shapes shapes;
  if (root.contains("shapes")) {
    const json& sj = object(root["shapes"], "shapes");
    for (auto it = sj.begin(); it != sj.end(); ++it) {
      if (is_note(it.key())) continue;
      shapes[it.key()] = parse_parts(it.value(), join("shapes", it.key()));
    }
  }
  return shapes;
}

JointDescription read_joint(const json& j, const std::string& jp, const Shapes& shapes) {
  object(j, jp);
  only_keys(j, jp, {"dof", "ratio", "theta_offset_deg", "d", "a", "alpha_deg", "min_deg", "max_deg", "link"});
  JointDescription jd;
  jd.dof = string(member(j, jp, "dof"), join(jp, "dof"));
  jd.ratio = j.contains("ratio") ? number(j["ratio"], join(jp, "ratio")) : 1.0;
  jd.theta_offset = number_field(j, jp, "theta_offset_deg") * kDeg;
  jd.d = number_field(j, jp, "d");
  jd.a = number_field(j, jp, "a");
  jd.alpha = number_field(j, jp, "alpha_deg") * kDeg;
  const auto lim = limits_deg(j, jp);
  jd.min = lim.first;
  jd.max = lim.second;
  jd.link = parse_link(member(j, jp, "link"), join(jp, "link"), shapes);
  return jd;
}

void read_chains(const json& root, const Shapes& shapes, HandDescription& d) {
  const json& cj = array(member(root, "", "chains"), "chains");
  for (size_t c = 0; c < cj.size(); ++c) {
    const std::string cp = at("chains", c);
    object(cj[c], cp);
    only_keys(cj[c], cp, {"name", "base", "joints"});
    ChainDescription chain;
    chain.name = string(member(cj[c], cp, "name"), join(cp, "name"));
    chain.base = parse_base(member(cj[c], cp, "base"), join(cp, "base"));
    const std::string jsp = join(cp, "joints");
    const json& jj = array(member(cj[c], cp, "joints"), jsp);
    for (size_t k = 0; k < jj.size(); ++k) chain.joints.push_back(read_joint(jj[k], at(jsp, k), shapes));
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
    read_header(root, d);
    read_dofs(root, d);
    const Shapes shapes = read_shapes(root);
    d.palm = parse_link(member(root, "", "palm"), "palm", shapes);
    read_chains(root, shapes, d);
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
