#include "detail/bullet_world.hpp"

#include "sqgrasp/mass_properties.hpp"

#include <BulletCollision/Gimpact/btGImpactCollisionAlgorithm.h>
#include <BulletCollision/Gimpact/btGImpactShape.h>
#include <btBulletCollisionCommon.h>
#include <btBulletDynamicsCommon.h>
#include <LinearMath/btConvexHullComputer.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

namespace sqgrasp::detail {

namespace {

btVector3 bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }

btTransform bt_metres(const Eigen::Isometry3d& pose_mm) {
  const Eigen::Matrix3d r = pose_mm.linear();
  btMatrix3x3 basis(r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2));
  return btTransform(basis, bt(pose_mm.translation() * kMetresPerMm));
}

Eigen::Isometry3d eig_mm(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  const btMatrix3x3& b = t.getBasis();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.linear()(i, j) = b[i][j];
  out.translation() = eig(t.getOrigin()) / kMetresPerMm;
  return out;
}

// Principal frame of a mass distribution: origin at the centre, axes the inertia's eigenvectors
// (right-handed), so Bullet's diagonal local inertia is exact.
void principal_frame(const MassProperties& mp, double density_kg_m3, PreparedBody& body) {
  body.mass = density_kg_m3 * mp.volume * 1e-9;                                           // mm^3 -> m^3
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(mp.inertia * density_kg_m3 * 1e-15);  // mm^5 -> m^5
  Eigen::Matrix3d axes = es.eigenvectors();
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  body.inertia = es.eigenvalues().cwiseMax(0.0);
  body.principal = Eigen::Isometry3d::Identity();
  body.principal.linear() = axes;
  body.principal.translation() = mp.center;
}

Vertices to_body_metres(const Vertices& v, const Eigen::Isometry3d& principal) {
  const Eigen::Isometry3d inv = principal.inverse();
  Vertices out(v.rows(), 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    out.row(i) = (inv * Eigen::Vector3d(v.row(i).transpose())).transpose() * kMetresPerMm;
  return out;
}

void require_density(double density) {
  if (!(density > 0.0) || !std::isfinite(density))
    throw std::invalid_argument("density = " + std::to_string(density) + " kg/m^3 is out of range: allowed > 0");
}

// A convex hull whose support function climbs the hull's edge graph (hull_support) instead of scanning
// every vertex, as Bullet's btConvexHullShape does: on the paper's 554-vertex object hulls that scan
// was ~55 % of a validation's time. The shape type is Bullet's custom polyhedral type (still
// polyhedral to Bullet) so that its non-virtual support dispatch, a switch on the type that inlines
// the scan for convex hulls, falls through to this class's virtual.
class ClimbingHullShape : public btConvexHullShape {
 public:
  explicit ClimbingHullShape(std::shared_ptr<const PreparedBody::Hull> hull)
      : btConvexHullShape(hull->vertices.data(), static_cast<int>(hull->vertices.rows()),
                          3 * static_cast<int>(sizeof(double))),
        hull_(std::move(hull)) {
    m_shapeType = CUSTOM_POLYHEDRAL_SHAPE_TYPE;
  }
  btVector3 localGetSupportingVertexWithoutMargin(const btVector3& d) const override {
    return bt(Eigen::Vector3d(hull_->vertices.row(hull_support(*hull_, eig(d))).transpose()));
  }
  void batchedUnitVectorGetSupportingVertexWithoutMargin(const btVector3* dirs, btVector3* out, int n) const override {
    for (int i = 0; i < n; ++i) out[i] = localGetSupportingVertexWithoutMargin(dirs[i]);
  }
  const char* getName() const override { return "sqgrasp::ClimbingHull"; }

 private:
  std::shared_ptr<const PreparedBody::Hull> hull_;  // shared: a world may outlive the PreparedBody
};

// Bullet's convex-convex narrow phase for a pair of climbing hulls, skipped on the steps at which the
// pair is provably too far apart for a contact. Bullet runs its full query (an overlap test, then GJK
// from a fixed start axis) on every pair whose bounding boxes overlap, and in a grasp close to half
// of them (the palm's parts, the knuckles, fingers off the object) stay apart. Before each query this
// tries one separating axis, the last one that worked or the direction between the shapes' origins:
// when the shapes' supports along it are farther apart than the query's reach (both margins + the
// manifold's breaking threshold), Bullet's GJK would add no point, so only the manifold's refresh
// runs, as Bullet's algorithm does then. Bullet's algorithm runs the pair's first query (which makes
// its manifold, in Bullet's order), so the results are Bullet's own, bit for bit.
class SeparationSkippingAlgorithm : public btCollisionAlgorithm {
 public:
  SeparationSkippingAlgorithm(const btCollisionAlgorithmConstructionInfo& ci, btCollisionAlgorithm* bullet,
                              long* skipped)
      : btCollisionAlgorithm(ci), bullet_(bullet), skipped_(skipped), shared_(ci.m_manifold != nullptr) {}
  ~SeparationSkippingAlgorithm() override {
    bullet_->~btCollisionAlgorithm();
    m_dispatcher->freeCollisionAlgorithm(bullet_);
  }
  void processCollision(const btCollisionObjectWrapper* a, const btCollisionObjectWrapper* b,
                        const btDispatcherInfo& info, btManifoldResult* out) override {
    if (manifold_ && separated(a, b, out->m_closestPointDistanceThreshold)) {
      ++*skipped_;
      out->setPersistentManifold(manifold_);
      if (!shared_) out->refreshContactPoints();
      return;
    }
    bullet_->processCollision(a, b, info, out);
    manifold_ = out->getPersistentManifold();
  }
  btScalar calculateTimeOfImpact(btCollisionObject* a, btCollisionObject* b, const btDispatcherInfo& info,
                                 btManifoldResult* out) override {
    return bullet_->calculateTimeOfImpact(a, b, info, out);
  }
  void getAllContactManifolds(btManifoldArray& manifolds) override { bullet_->getAllContactManifolds(manifolds); }

  struct CreateFunc : public btCollisionAlgorithmCreateFunc {
    btCollisionAlgorithmCreateFunc* bullet = nullptr;  // the configuration's convex-convex algorithm
    long skipped = 0;                                  // queries skipped by this world's pairs
    btCollisionAlgorithm* CreateCollisionAlgorithm(btCollisionAlgorithmConstructionInfo& ci,
                                                   const btCollisionObjectWrapper* a,
                                                   const btCollisionObjectWrapper* b) override {
      btCollisionAlgorithm* inner = bullet->CreateCollisionAlgorithm(ci, a, b);
      void* mem = ci.m_dispatcher1->allocateCollisionAlgorithm(sizeof(SeparationSkippingAlgorithm));
      return new (mem) SeparationSkippingAlgorithm(ci, inner, &skipped);
    }
  };

 private:
  // True when a plane separates the two shapes' cores by more than a contact query's reach.
  bool separated(const btCollisionObjectWrapper* a, const btCollisionObjectWrapper* b, double extra) {
    const auto* sa = static_cast<const btConvexShape*>(a->getCollisionShape());
    const auto* sb = static_cast<const btConvexShape*>(b->getCollisionShape());
    const btTransform& ta = a->getWorldTransform();
    const btTransform& tb = b->getWorldTransform();
    const double reach = sa->getMargin() + sb->getMargin() + manifold_->getContactBreakingThreshold() + extra;
    // Along unit n (from b toward a): a's lowest point minus b's highest.
    auto gap = [&](const btVector3& n) {
      const btVector3 pa = ta(sa->localGetSupportingVertexWithoutMargin((-n) * ta.getBasis()));
      const btVector3 pb = tb(sb->localGetSupportingVertexWithoutMargin(n * tb.getBasis()));
      return n.dot(pa) - n.dot(pb);
    };
    constexpr double kSafety = 1e-9;  // m: far above the supports' rounding, far below any contact's reach
    if (axis_.length2() > 0.5 && gap(axis_) > reach + kSafety) return true;
    btVector3 n = ta.getOrigin() - tb.getOrigin();
    if (!(n.length2() > 1e-24)) return false;
    n.normalize();
    if (gap(n) > reach + kSafety) {
      axis_ = n;
      return true;
    }
    axis_.setZero();
    return false;
  }

  btCollisionAlgorithm* bullet_;
  long* skipped_;
  bool shared_;                               // the manifold is a compound's (it refreshes it)
  btPersistentManifold* manifold_ = nullptr;  // set by Bullet's first query
  btVector3 axis_{0, 0, 0};                   // unit, or zero: none proved the last separation
};

constexpr int kStartCells = 8;  // per cube face edge: 384 cells, a few hull vertices' worth each

// The cube-map cell of direction d: the face of its largest component, then the other two (divided by
// it, so in [-1, 1]) on a kStartCells grid.
int start_cell(const Eigen::Vector3d& d) {
  int axis;
  d.cwiseAbs().maxCoeff(&axis);
  const double m = std::abs(d[axis]);
  auto bin = [&](double x) {
    return std::clamp(static_cast<int>((x / m + 1.0) * 0.5 * kStartCells), 0, kStartCells - 1);
  };
  const int face = 2 * axis + (d[axis] < 0 ? 1 : 0);
  return (face * kStartCells + bin(d[(axis + 1) % 3])) * kStartCells + bin(d[(axis + 2) % 3]);
}

}  // namespace

PreparedBody::Hull convex_hull_graph(const Vertices& points) {
  PreparedBody::Hull hull;
  btConvexHullComputer computer;
  if (points.rows() >= 1)
    computer.compute(points.data(), 3 * static_cast<int>(sizeof(double)), static_cast<int>(points.rows()), 0.0, 0.0);
  const int n = computer.vertices.size();
  if (n == 0) {  // nothing Bullet could hull: every point, no edges (climb_support then scans)
    hull.vertices = points;
    return hull;
  }
  // The input's own coordinates: the computer's are rebuilt from its integer grid.
  hull.vertices.resize(n, 3);
  for (int i = 0; i < n; ++i) hull.vertices.row(i) = points.row(computer.original_vertex_index[i]);
  std::vector<std::vector<int>> neighbours(static_cast<size_t>(n));
  for (int e = 0; e < computer.edges.size(); ++e) {  // each edge once per direction
    const btConvexHullComputer::Edge& edge = computer.edges[e];
    neighbours[static_cast<size_t>(edge.getSourceVertex())].push_back(edge.getTargetVertex());
  }
  hull.offsets.assign(1, 0);
  for (const std::vector<int>& nb : neighbours) {
    hull.adjacent.insert(hull.adjacent.end(), nb.begin(), nb.end());
    hull.offsets.push_back(static_cast<int>(hull.adjacent.size()));
  }
  hull.starts.assign(6 * kStartCells * kStartCells, 0);
  int last = 0;
  for (int face = 0; face < 6; ++face)
    for (int i = 0; i < kStartCells; ++i)
      for (int j = 0; j < kStartCells; ++j) {
        Eigen::Vector3d d;
        const int axis = face / 2;
        d[axis] = face % 2 ? -1.0 : 1.0;
        d[(axis + 1) % 3] = (i + 0.5) * 2.0 / kStartCells - 1.0;
        d[(axis + 2) % 3] = (j + 0.5) * 2.0 / kStartCells - 1.0;
        last = climb_support(hull, d, last);
        hull.starts[static_cast<size_t>(start_cell(d))] = last;
      }
  return hull;
}

int hull_support(const PreparedBody::Hull& hull, const Eigen::Vector3d& d) {
  return climb_support(hull, d, hull.starts.empty() ? 0 : hull.starts[static_cast<size_t>(start_cell(d))]);
}

int climb_support(const PreparedBody::Hull& hull, const Eigen::Vector3d& d, int start) {
  const double* xyz = hull.vertices.data();  // row-major: vertex i at xyz[3 i .. 3 i + 2]
  const auto along = [&](int i) { return xyz[3 * i] * d.x() + xyz[3 * i + 1] * d.y() + xyz[3 * i + 2] * d.z(); };
  const int n = static_cast<int>(hull.vertices.rows());
  if (hull.offsets.empty()) {  // no edge graph: the full scan
    int best = 0;
    for (int i = 1; i < n; ++i)
      if (along(i) > along(best)) best = i;
    return best;
  }
  int best = start >= 0 && start < n ? start : 0;
  double best_along = along(best);
  // Steepest ascent: strictly better each move, so it ends, at a vertex no neighbour beats.
  for (bool moved = true; moved;) {
    moved = false;
    const int here = best;
    for (int k = hull.offsets[here]; k < hull.offsets[here + 1]; ++k) {
      const int v = hull.adjacent[k];
      const double a = along(v);
      if (a > best_along) {
        best = v;
        best_along = a;
        moved = true;
      }
    }
  }
  return best;
}

PreparedBody prepare_convex_parts(const std::vector<TriangleMesh>& parts, const TriangleMesh& whole,
                                  double density_kg_m3, double margin_mm) {
  require_density(density_kg_m3);
  PreparedBody body;
  principal_frame(mass_properties(whole), density_kg_m3, body);
  body.convex = true;
  for (const TriangleMesh& p : parts)
    body.parts.push_back(
        std::make_shared<const PreparedBody::Hull>(convex_hull_graph(to_body_metres(p.vertices, body.principal))));
  body.margin = margin_mm * kMetresPerMm;
  return body;
}

PreparedBody prepare_solid(const TriangleMesh& mesh, double density_kg_m3, double margin_mm,
                           double convex_tolerance_mm) {
  require_density(density_kg_m3);
  PreparedBody body;
  principal_frame(mass_properties(mesh), density_kg_m3, body);
  body.margin = margin_mm * kMetresPerMm;
  body.convex = convexity_defect(mesh) <= convex_tolerance_mm;
  if (body.convex) {
    body.parts.push_back(
        std::make_shared<const PreparedBody::Hull>(convex_hull_graph(to_body_metres(mesh.vertices, body.principal))));
  } else {
    body.mesh.vertices = to_body_metres(mesh.vertices, body.principal);
    body.mesh.faces = mesh.faces;
  }
  return body;
}

namespace {

// Bullet's default pools hold 4,096 manifolds and 4,096 pair algorithms, built (every element touched)
// with each world: ~5 % of a validation's time. A grasp's world has ~20 convex pairs (the hand's parts
// against the object), each with two algorithms (Bullet's and the skipping one); past the pools Bullet
// allocates from the heap.
btDefaultCollisionConstructionInfo small_pools() {
  btDefaultCollisionConstructionInfo info;
  info.m_defaultMaxPersistentManifoldPoolSize = 64;
  info.m_defaultMaxCollisionAlgorithmPoolSize = 128;
  return info;
}

}  // namespace

struct BulletWorld::Impl {
  double dt;
  btDefaultCollisionConfiguration config{small_pools()};
  SeparationSkippingAlgorithm::CreateFunc skipping;
  btCollisionDispatcher dispatcher{&config};
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btDiscreteDynamicsWorld world{&dispatcher, &broadphase, &solver, &config};
  std::vector<std::unique_ptr<btCollisionShape>> shapes;  // children and compounds, owned here
  std::vector<std::unique_ptr<btTriangleIndexVertexArray>> meshes;
  std::vector<std::vector<int>> mesh_indices;
  std::vector<std::vector<btScalar>> mesh_vertices;
  std::vector<std::unique_ptr<btRigidBody>> bodies;
  std::vector<Eigen::Isometry3d> principal;  // per body: its body frame in its source frame (mm)
  struct Hinge {
    std::unique_ptr<btHingeConstraint> c;
    int parent, child;
    btTransform in_parent, in_child;  // the joint frame in each body's frame
    double sign = 1.0;                // Bullet's hinge angle = sign x the child's turn about +z
  };
  std::vector<Hinge> hinges;
  std::vector<std::unique_ptr<btSliderConstraint>> sliders;  // Bullet's slider: along its frames' x
  std::vector<std::unique_ptr<btTypedConstraint>> couplings;

  Impl(double time_step, int iterations, bool skip_separated) : dt(time_step) {
    btGImpactCollisionAlgorithm::registerAlgorithm(&dispatcher);
    skipping.bullet =
        config.getCollisionAlgorithmCreateFunc(CUSTOM_POLYHEDRAL_SHAPE_TYPE, CUSTOM_POLYHEDRAL_SHAPE_TYPE);
    if (skip_separated)
      dispatcher.registerCollisionCreateFunc(CUSTOM_POLYHEDRAL_SHAPE_TYPE, CUSTOM_POLYHEDRAL_SHAPE_TYPE, &skipping);
    world.setGravity(btVector3(0, 0, 0));
    btContactSolverInfo& info = world.getSolverInfo();
    info.m_numIterations = iterations;
    info.m_restitution = 0.0;
    // Bullet's default is one friction direction per contact, along the sliding velocity (or an
    // arbitrary tangent at rest): a body at rest then has static friction along one tangent only.
    // Two directions give static friction in the whole tangent plane, the first still along the slip.
    info.m_solverMode |= SOLVER_USE_2_FRICTION_DIRECTIONS;
    // Bullet resolves penetrations shallower than this threshold (default 4 cm) by Baumgarte
    // stabilisation, i.e. by adding velocity: the margins' sub-mm overlap at the kinematic start then
    // launched the object at ~0.1 m/s. Split impulse for every penetration corrects positions only.
    info.m_splitImpulse = 1;
    info.m_splitImpulsePenetrationThreshold = 0.0;
  }
  ~Impl() {
    for (auto& h : hinges) world.removeConstraint(h.c.get());
    for (auto& s : sliders) world.removeConstraint(s.get());
    for (auto& c : couplings) world.removeConstraint(c.get());
    for (auto& b : bodies) world.removeRigidBody(b.get());
  }
  btCollisionShape* make_shape(const PreparedBody& pb) {
    if (!pb.convex) {
      mesh_indices.emplace_back(pb.mesh.faces.data(), pb.mesh.faces.data() + pb.mesh.faces.size());
      mesh_vertices.emplace_back(pb.mesh.vertices.data(), pb.mesh.vertices.data() + pb.mesh.vertices.size());
      meshes.push_back(std::make_unique<btTriangleIndexVertexArray>(
          static_cast<int>(pb.mesh.faces.rows()), mesh_indices.back().data(), 3 * static_cast<int>(sizeof(int)),
          static_cast<int>(pb.mesh.vertices.rows()), mesh_vertices.back().data(),
          3 * static_cast<int>(sizeof(btScalar))));
      auto g = std::make_unique<btGImpactMeshShape>(meshes.back().get());
      g->setMargin(pb.margin);
      g->updateBound();
      shapes.push_back(std::move(g));
      return shapes.back().get();
    }
    std::vector<btCollisionShape*> hulls;
    for (const std::shared_ptr<const PreparedBody::Hull>& part : pb.parts) {
      auto h = std::make_unique<ClimbingHullShape>(part);
      h->setMargin(pb.margin);
      hulls.push_back(h.get());
      shapes.push_back(std::move(h));
    }
    if (hulls.size() == 1) return hulls[0];
    auto compound = std::make_unique<btCompoundShape>(false, static_cast<int>(hulls.size()));
    btTransform id;
    id.setIdentity();
    for (btCollisionShape* h : hulls) compound->addChildShape(id, h);
    shapes.push_back(std::move(compound));
    return shapes.back().get();
  }
  btRigidBody& body(int i) const {
    if (i < 0 || i >= static_cast<int>(bodies.size())) throw std::out_of_range("body index " + std::to_string(i));
    return *bodies[static_cast<size_t>(i)];
  }
};

BulletWorld::BulletWorld(double time_step, int iterations, bool skip_separated)
    : impl_(std::make_unique<Impl>(time_step, iterations, skip_separated)) {}
BulletWorld::~BulletWorld() = default;

int BulletWorld::add_body(const PreparedBody& pb, const Eigen::Isometry3d& pose, bool dynamic, double friction,
                          int group, int mask, bool kinematic) {
  btCollisionShape* shape = impl_->make_shape(pb);
  const double mass = dynamic ? pb.mass : 0.0;
  btRigidBody::btRigidBodyConstructionInfo info(mass, nullptr, shape, dynamic ? bt(pb.inertia) : btVector3(0, 0, 0));
  info.m_startWorldTransform = bt_metres(pose * pb.principal);
  info.m_friction = friction;
  info.m_restitution = 0.0;
  info.m_linearDamping = 0.0;
  info.m_angularDamping = 0.0;
  auto b = std::make_unique<btRigidBody>(info);
  if (kinematic && !dynamic) b->setCollisionFlags(b->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  // Nothing may fall asleep mid-protocol: a sleeping object would "hold" under any load.
  b->setActivationState(DISABLE_DEACTIVATION);
  impl_->world.addRigidBody(b.get(), group, mask);
  impl_->bodies.push_back(std::move(b));
  impl_->principal.push_back(pb.principal);
  return static_cast<int>(impl_->bodies.size()) - 1;
}

void BulletWorld::set_pose(int body, const Eigen::Isometry3d& pose) {
  btRigidBody& b = impl_->body(body);
  if (!b.isKinematicObject())
    throw std::invalid_argument("set_pose: body " + std::to_string(body) + " is not kinematic");
  // No motion state: Bullet's step takes the velocity from the last step's transform to this one.
  b.setWorldTransform(bt_metres(pose * impl_->principal[static_cast<size_t>(body)]));
}

void BulletWorld::set_gravity(const Eigen::Vector3d& g) { impl_->world.setGravity(bt(g)); }

void BulletWorld::set_body_gravity(int body, const Eigen::Vector3d& g) {
  btRigidBody& b = impl_->body(body);
  b.setFlags(b.getFlags() | BT_DISABLE_WORLD_GRAVITY);
  b.setGravity(bt(g));
}

void BulletWorld::set_factors(int body, const Eigen::Vector3d& linear, const Eigen::Vector3d& angular) {
  impl_->body(body).setLinearFactor(bt(linear));
  impl_->body(body).setAngularFactor(bt(angular));
}

int BulletWorld::add_hinge(int parent, int child, const Eigen::Isometry3d& joint_frame, double lo, double hi) {
  btRigidBody& a = impl_->body(parent);
  btRigidBody& b = impl_->body(child);
  const btTransform jf = bt_metres(joint_frame);
  Impl::Hinge h;
  h.parent = parent;
  h.child = child;
  h.in_parent = a.getWorldTransform().inverse() * jf;
  h.in_child = b.getWorldTransform().inverse() * jf;
  h.c = std::make_unique<btHingeConstraint>(a, b, h.in_parent, h.in_child, false);
  // Bullet's hinge angle may count the child's turn about +z either way; probe it once so the limits
  // are the model's whatever the convention.
  btTransform turned = b.getWorldTransform() * h.in_child;
  turned.setBasis(turned.getBasis() * btMatrix3x3(btQuaternion(btVector3(0, 0, 1), 0.1)));
  turned = turned * h.in_child.inverse();
  const double probe = h.c->getHingeAngle(a.getWorldTransform(), turned);
  h.sign = probe > 0 ? 1.0 : -1.0;
  impl_->world.addConstraint(h.c.get(), true);  // linked bodies do not collide with each other
  impl_->hinges.push_back(std::move(h));
  const int index = static_cast<int>(impl_->hinges.size()) - 1;
  set_hinge_limits(index, lo, hi);
  return index;
}

void BulletWorld::set_hinge_limits(int hinge, double lo, double hi) {
  Impl::Hinge& h = impl_->hinges.at(static_cast<size_t>(hinge));
  if (h.sign > 0)
    h.c->setLimit(lo, hi);
  else
    h.c->setLimit(-hi, -lo);
}

void BulletWorld::set_hinge_motor(int hinge, double velocity, double max_torque) {
  Impl::Hinge& h = impl_->hinges.at(static_cast<size_t>(hinge));
  h.c->enableAngularMotor(true, h.sign * velocity, max_torque * impl_->dt);
}

Eigen::Vector3d BulletWorld::hinge_axis(int hinge) const {
  const Impl::Hinge& h = impl_->hinges.at(static_cast<size_t>(hinge));
  const btTransform f = impl_->body(h.parent).getWorldTransform() * h.in_parent;
  return eig(f.getBasis().getColumn(2)).normalized();
}

double BulletWorld::hinge_angle(int hinge) const {
  const Impl::Hinge& h = impl_->hinges.at(static_cast<size_t>(hinge));
  const btTransform fa = impl_->body(h.parent).getWorldTransform() * h.in_parent;
  const btTransform fb = impl_->body(h.child).getWorldTransform() * h.in_child;
  const btMatrix3x3 rel = fa.getBasis().transpose() * fb.getBasis();
  return std::atan2(rel[1][0], rel[0][0]);
}

int BulletWorld::hinge_parent(int hinge) const { return impl_->hinges.at(static_cast<size_t>(hinge)).parent; }
int BulletWorld::hinge_child(int hinge) const { return impl_->hinges.at(static_cast<size_t>(hinge)).child; }

int BulletWorld::add_slider(int parent, int child, const Eigen::Isometry3d& joint_frame, double lo, double hi) {
  btRigidBody& a = impl_->body(parent);
  btRigidBody& b = impl_->body(child);
  // Bullet slides along its frames' x: turn the joint frame so that its x is the joint's z.
  btTransform jf = bt_metres(joint_frame);
  jf.setBasis(jf.getBasis() * btMatrix3x3(btQuaternion(btVector3(0, 1, 0), -SIMD_HALF_PI)));
  auto s = std::make_unique<btSliderConstraint>(a, b, a.getWorldTransform().inverse() * jf,
                                                b.getWorldTransform().inverse() * jf, true);
  s->setLowerLinLimit(lo * kMetresPerMm);
  s->setUpperLinLimit(hi * kMetresPerMm);
  s->setLowerAngLimit(0.0);
  s->setUpperAngLimit(0.0);
  impl_->world.addConstraint(s.get(), true);
  impl_->sliders.push_back(std::move(s));
  return static_cast<int>(impl_->sliders.size()) - 1;
}

void BulletWorld::set_slider_motor(int slider, double velocity, double max_force) {
  btSliderConstraint& s = *impl_->sliders.at(static_cast<size_t>(slider));
  s.setPoweredLinMotor(true);
  s.setTargetLinMotorVelocity(velocity * kMetresPerMm);
  s.setMaxLinMotorForce(max_force);
}

double BulletWorld::slider_position(int slider) const {
  btSliderConstraint& s = *impl_->sliders.at(static_cast<size_t>(slider));
  s.calculateTransforms(s.getRigidBodyA().getWorldTransform(), s.getRigidBodyB().getWorldTransform());
  return s.getLinearPos() / kMetresPerMm;
}

void BulletWorld::apply_force(int body, const Eigen::Vector3d& force) {
  impl_->body(body).applyCentralForce(bt(force));
}
void BulletWorld::apply_torque(int body, const Eigen::Vector3d& torque) { impl_->body(body).applyTorque(bt(torque)); }

namespace {

// The linkage of BulletWorld::couple: one constraint row, d/dt (q_a / r_a - q_b / r_b) = -erp fps
// (q_a / r_a - q_b / r_b), in the common DOF's units (a slider's metres per second become mm/s). A
// joint's rate is its child's velocity (along the axis for a slider, about it for a hinge) less its
// parent's at the child, and the parent is fixed or kinematic, so its part is known: the right-hand side.
class CouplingConstraint : public btTypedConstraint {
 public:
  struct End {
    btRigidBody* child;
    btRigidBody* parent;
    bool slider;
    double ratio;
    std::function<Eigen::Vector3d()> axis;  // world, unit, now
    std::function<double()> position;       // rad or mm since the joint was added
  };
  CouplingConstraint(End a, End b)
      : btTypedConstraint(D6_SPRING_2_CONSTRAINT_TYPE, *a.child, *b.child), a_(std::move(a)), b_(std::move(b)) {}
  void getInfo1(btConstraintInfo1* info) override {
    info->m_numConstraintRows = 1;
    info->nub = 5;
  }
  void getInfo2(btConstraintInfo2* info) override {
    const Eigen::Vector3d xa = a_.axis(), xb = b_.axis();
    const double ka = (a_.slider ? 1.0 / kMetresPerMm : 1.0) / a_.ratio;  // DOF units per joint unit (SI)
    const double kb = (b_.slider ? 1.0 / kMetresPerMm : 1.0) / b_.ratio;
    btScalar* ja = a_.slider ? info->m_J1linearAxis : info->m_J1angularAxis;
    btScalar* jb = b_.slider ? info->m_J2linearAxis : info->m_J2angularAxis;
    for (int i = 0; i < 3; ++i) {
      ja[i] = ka * xa[i];
      jb[i] = -kb * xb[i];
    }
    const double error = a_.position() / a_.ratio - b_.position() / b_.ratio;
    info->m_constraintError[0] = ka * parent_rate(a_, xa) - kb * parent_rate(b_, xb) - info->erp * info->fps * error;
  }
  void setParam(int, btScalar, int) override {}
  btScalar getParam(int, int) const override { return 0.0; }

 private:
  static double parent_rate(const End& e, const Eigen::Vector3d& axis) {
    if (!e.slider) return eig(e.parent->getAngularVelocity()).dot(axis);
    const btVector3 at = e.child->getCenterOfMassPosition() - e.parent->getCenterOfMassPosition();
    return eig(e.parent->getVelocityInLocalPoint(at)).dot(axis);
  }
  End a_, b_;
};

}  // namespace

Eigen::Vector3d BulletWorld::slider_axis(int slider) const {
  const btSliderConstraint& s = *impl_->sliders.at(static_cast<size_t>(slider));
  const btTransform f = s.getRigidBodyA().getWorldTransform() * s.getFrameOffsetA();
  return eig(f.getBasis().getColumn(0)).normalized();  // Bullet's slider axis, the joint frame's z
}

void BulletWorld::couple(const JointRef& a, const JointRef& b) {
  auto end = [&](const JointRef& j) {
    CouplingConstraint::End e;
    e.slider = j.slider;
    e.ratio = j.ratio;
    if (j.slider) {
      btTypedConstraint& s = *impl_->sliders.at(static_cast<size_t>(j.index));  // the base's non-const bodies
      e.parent = &s.getRigidBodyA();
      e.child = &s.getRigidBodyB();
      e.axis = [this, i = j.index] { return slider_axis(i); };
      e.position = [this, i = j.index] { return slider_position(i); };
    } else {
      const Impl::Hinge& h = impl_->hinges.at(static_cast<size_t>(j.index));
      e.parent = &impl_->body(h.parent);
      e.child = &impl_->body(h.child);
      e.axis = [this, i = j.index] { return hinge_axis(i); };
      e.position = [this, i = j.index] { return hinge_angle(i); };
    }
    if (!e.parent->isStaticOrKinematicObject())
      throw std::invalid_argument("couple: a coupled joint's parent must be fixed or kinematic");
    if (!(std::abs(j.ratio) > 0)) throw std::invalid_argument("couple: ratio must be non-zero");
    return e;
  };
  auto c = std::make_unique<CouplingConstraint>(end(a), end(b));
  impl_->world.addConstraint(c.get(), true);
  impl_->couplings.push_back(std::move(c));
}

// One fixed step: maxSubSteps 0 makes Bullet take exactly dt, with no interpolation or accumulator.
void BulletWorld::step() { impl_->world.stepSimulation(impl_->dt, 0, impl_->dt); }

bool BulletWorld::is_dynamic(int body) const { return !impl_->body(body).isStaticOrKinematicObject(); }

Eigen::Isometry3d BulletWorld::pose(int body) const {
  return eig_mm(impl_->body(body).getWorldTransform()) * impl_->principal[static_cast<size_t>(body)].inverse();
}

Eigen::Vector3d BulletWorld::center_of_mass(int body) const {
  return eig(impl_->body(body).getWorldTransform().getOrigin()) / kMetresPerMm;
}

double BulletWorld::kinetic_energy(int body) const {
  const btRigidBody& b = impl_->body(body);
  if (b.getInvMass() == 0) return 0.0;
  const btVector3 v = b.getLinearVelocity(), w = b.getAngularVelocity();
  const btMatrix3x3 inv_i = b.getInvInertiaTensorWorld();
  return 0.5 * v.length2() / b.getInvMass() + 0.5 * w.dot(inv_i.inverse() * w);
}

bool BulletWorld::at_rest(double speed_mm_s, double spin_rad_s) const {
  const double speed = speed_mm_s * kMetresPerMm;
  for (const auto& b : impl_->bodies) {
    if (b->isStaticOrKinematicObject()) continue;
    if (b->getLinearVelocity().length() >= speed || b->getAngularVelocity().length() >= spin_rad_s) return false;
  }
  return true;
}

long BulletWorld::skipped_queries() const { return impl_->skipping.skipped; }

bool BulletWorld::touching(int body, double distance_mm) const {
  const btCollisionObject* me = &impl_->body(body);
  btDispatcher* d = impl_->world.getDispatcher();
  for (int m = 0; m < d->getNumManifolds(); ++m) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(m);
    if (pm->getBody0() != me && pm->getBody1() != me) continue;
    for (int p = 0; p < pm->getNumContacts(); ++p)
      if (pm->getContactPoint(p).getDistance() < distance_mm * kMetresPerMm) return true;
  }
  return false;
}

std::vector<BulletWorld::ContactPoint> BulletWorld::contacts() const {
  std::vector<ContactPoint> out;
  auto index = [&](const btCollisionObject* o) {
    for (size_t i = 0; i < impl_->bodies.size(); ++i)
      if (impl_->bodies[i].get() == o) return static_cast<int>(i);
    return -1;
  };
  btDispatcher* d = impl_->world.getDispatcher();
  for (int m = 0; m < d->getNumManifolds(); ++m) {
    const btPersistentManifold* pm = d->getManifoldByIndexInternal(m);
    for (int p = 0; p < pm->getNumContacts(); ++p) {
      const btManifoldPoint& cp = pm->getContactPoint(p);
      out.push_back({index(pm->getBody0()), index(pm->getBody1()), cp.getDistance() / kMetresPerMm,
                     eig(cp.getPositionWorldOnB()) / kMetresPerMm, eig(cp.m_normalWorldOnB)});
    }
  }
  return out;
}

int BulletWorld::num_bodies() const { return static_cast<int>(impl_->bodies.size()); }

}  // namespace sqgrasp::detail
