#include "detail/tester_model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sqgrasp/materials.hpp"
#include "sqgrasp/mesh.hpp"

namespace sqgrasp::detail {

namespace {

// Upper bounds of a vertex's distance from each joint axis up the link's chain, per unit of joint speed
// (for a prismatic joint: 1, the speed every point of the links after it moves at).
//
// Why they are conservative: a point of the link moves, per unit of the close parameter, at most the
// sum over the moving joints of |dq/ds| times its distance from that joint's axis (revolute: |w x (p -
// o)| <= |p - o| for any point o on the axis) or times |axis| = 1 (prismatic); the straight distance a
// point travels in a step is at most the length of its path (a chord is shorter than its arc). So it
// suffices to bound |p - o| over every configuration, which the walk below does with the triangle
// inequality, from the link outward to the chain base, carrying a bound `r` on the vertex's distance
// from a point fixed in the current frame:
//  - a DH joint turns about the z axis of the frame before it, through that frame's origin; for the
//    link's own DH joint the distance from it is |Tz(d) Tx(a) Rx(alpha) v| exactly (the turn Rz keeps
//    it), and going up one DH joint adds the fixed origin-to-origin offset sqrt(d^2 + a^2);
//  - a general revolute joint turns about an axis through its joint frame's origin, which is the link
//    frame's origin (a rotation fixes it), so the distance from it is at most |v| for its own link;
//    going up adds |origin translation| (the joint frame's origin in the frame before);
//  - a prismatic joint moves its link frame's origin by m * axis in the joint frame, m its motion value
//    in [min + offset, max + offset]: going up adds |origin translation| + max |m|.
// For a chain of DH joints only this is the computation it always was (bit for bit).
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
std::vector<std::pair<int, double>> chain_levers(const HandModel& hand, const LinkModel& link,
                                                 const Vertices& vertices) {
  std::vector<std::pair<int, double>> out;
  if (link.chain < 0) return out;
  const auto& joints = hand.joints();
  const ChainModel& chain = hand.chains()[link.chain];
  const auto at = std::find(chain.joints.begin(), chain.joints.end(), link.joint);
  const int idx = static_cast<int>(at - chain.joints.begin());
  const JointModel& jk = joints[link.joint];
  // r bounds the distance from the frame before joint m (DH) or from joint m's link frame origin
  // (general) while joint m is visited.
  double rho = 0;
  if (jk.type == JointType::DH) {
    const Eigen::Isometry3d fixed = dh_transform(0.0, jk.d, jk.a, jk.alpha);
    for (Eigen::Index i = 0; i < vertices.rows(); ++i)
      rho = std::max(rho, (fixed * Eigen::Vector3d(vertices.row(i).transpose())).norm());
  } else {
    for (Eigen::Index i = 0; i < vertices.rows(); ++i) rho = std::max(rho, vertices.row(i).norm());
  }
  double lever = rho;
  for (int m = idx; m >= 0; --m) {
    const JointModel& jm = joints[chain.joints[m]];
    if (jm.type == JointType::Prismatic) {
      out.emplace_back(chain.joints[m], 1.0);
      lever += jm.origin.translation().norm() + std::max(std::abs(jm.min + jm.offset), std::abs(jm.max + jm.offset));
    } else {
      out.emplace_back(chain.joints[m], lever);
      if (jm.type == JointType::Revolute) lever += jm.origin.translation().norm();
    }
    // Now r bounds the distance from the frame before joint m, the link frame of joint m - 1.
    if (m > 0) {
      const JointModel& jp = joints[chain.joints[m - 1]];
      if (jp.type == JointType::DH) lever += std::hypot(jp.d, jp.a);
    }
  }
  return out;
}

LinkGeometry link_geometry(const HandModel& hand, const LinkModel& link) {
  LinkGeometry g;
  g.bvh = make_bvh(link.mesh);
  g.vertices = link.mesh.vertices;
  g.faces = link.mesh.faces;
  for (const TriangleMesh& part : link.parts) g.parts.emplace_back(part);
  g.face_normals.setZero(g.faces.rows(), 3);
  for (Eigen::Index f = 0; f < g.faces.rows(); ++f) {
    const Eigen::Vector3d a = g.vertices.row(g.faces(f, 0)), b = g.vertices.row(g.faces(f, 1)),
                          c = g.vertices.row(g.faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() > 0.0) g.face_normals.row(f) = n.normalized().transpose();
  }
  if (g.parts.empty()) throw std::invalid_argument("hand link " + link.name + " has no convex parts");
  // The merged mesh must be the parts one after the other for the per-part contact search.
  Eigen::Index nf = 0, nv = 0;
  bool match = link.parts.size() <= 64;
  for (size_t p = 0; p < link.parts.size() && match; ++p) {
    const TriangleMesh& part = link.parts[p];
    if (nf + part.faces.rows() > g.faces.rows() || nv + part.vertices.rows() > g.vertices.rows()) {
      match = false;
      break;
    }
    match = (g.vertices.middleRows(nv, part.vertices.rows()).array() == part.vertices.array()).all() &&
            (g.faces.middleRows(nf, part.faces.rows()).array() == part.faces.array() + static_cast<int>(nv)).all();
    for (Eigen::Index f = 0; f < part.faces.rows(); ++f) g.face_part.push_back(static_cast<int>(p));
    nf += part.faces.rows();
    nv += part.vertices.rows();
  }
  g.parts_match_mesh = match && nf == g.faces.rows() && nv == g.vertices.rows();
  for (Eigen::Index i = 0; i < g.vertices.rows(); ++i) g.radius = std::max(g.radius, g.vertices.row(i).norm());
  g.lever = chain_levers(hand, link, g.vertices);
  return g;
}

}  // namespace

TesterModel::TesterModel(std::shared_ptr<const HandModel> hand_in, std::shared_ptr<const GraspObject> object_in,
                         const TesterOptions& opt)
    : hand_ptr(std::move(hand_in)),
      object_ptr(std::move(object_in)),
      hand(*hand_ptr),
      object(*object_ptr),
      options(opt) {
  bool exact = !options.reference_distances;
  for (int b = 0; b < hand.num_links(); ++b) {
    links.push_back(link_geometry(hand, hand.links()[b]));
    exact = exact && links.back().parts_match_mesh;
  }
  self_pairs = hand.self_collision_pairs();
  for (int d = 0; d < hand.num_dofs(); ++d)
    if (hand.dofs()[d].name == "spread") spread_dof = d;
  object_radius = sqgrasp::max_radius(object.mesh(), object.center());
  mu.resize(hand.num_links());
  for (int b = 0; b < hand.num_links(); ++b) mu[b] = static_friction(hand.links()[b].material, object.material());
  if (exact)
    distance = std::make_unique<ExactPartsBackend>();
  else
    distance = std::make_unique<FclReferenceBackend>();
}

Workspace::Workspace(const TesterModel& m, const Eigen::Isometry3d& start_pose, double spread)
    : start(start_pose), palm(start_pose) {
  Eigen::VectorXd dofs = Eigen::VectorXd::Zero(m.hand.num_dofs());
  if (m.spread_dof >= 0) dofs[m.spread_dof] = spread;
  state = m.hand.initial_state(dofs);
  m.distance->prepare(m, *this);
  update_poses(m.hand);
  approach = (start.linear() * m.hand.approach_direction()).normalized();
}

void Workspace::update_poses(const HandModel& hand) {
  if (posed_joints_.size() == 0)
    hand.link_poses(palm, state.joints, poses);
  else
    hand.update_link_poses(palm, state.joints, posed_palm_, posed_joints_, poses);
  posed_palm_ = palm;
  posed_joints_ = state.joints;
  ++version;
}

}  // namespace sqgrasp::detail
