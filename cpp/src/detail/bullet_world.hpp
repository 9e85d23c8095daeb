// A small Bullet world for dynamic validation: bodies made from sqgrasp meshes (mm) and simulated in
// SI units. Bullet's defaults (collision margins, contact breaking threshold 0.02, split-impulse
// penetration threshold 0.04, sleeping thresholds) are tuned for metre-sized scenes; a scene in mm
// would be a scene of 100 m objects to them, so every length crosses this boundary once, mm -> m, and
// nothing else in sqgrasp sees metres. Pimpl: no Bullet header leaks out of the core.
#pragma once

#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>
#include <vector>

namespace sqgrasp::detail {

constexpr double kMetresPerMm = 1e-3;

/// A rigid body's geometry and mass, prepared once and shared read-only by any number of worlds. The
/// body frame is the principal frame (origin at the centre of mass, axes along the principal axes of
/// inertia), as Bullet wants it; `principal` is that frame's pose in the source frame (mm).
struct PreparedBody {
  double mass = 0.0;                                  ///< kg
  Eigen::Vector3d inertia = Eigen::Vector3d::Zero();  ///< principal moments, kg m^2
  Eigen::Isometry3d principal = Eigen::Isometry3d::Identity();
  bool convex = true;  ///< true: `parts` are convex hulls; false: `mesh` is a GImpact triangle mesh
  /// A convex part: its hull's vertices (body frame, metres) and the hull's edges as adjacency lists
  /// (vertex i's neighbours are adjacent[offsets[i]] .. adjacent[offsets[i + 1] - 1]).
  /// `starts`: for each cell of a cube map of directions (kStartCells x kStartCells per face), the
  /// support vertex of the cell's centre direction, where a climb for any direction in the cell starts.
  struct Hull {
    Vertices vertices;
    std::vector<int> offsets, adjacent;
    std::vector<int> starts;
  };
  std::vector<std::shared_ptr<const Hull>> parts;  ///< shared with every world's shape built from them
  TriangleMesh mesh;                               ///< the concave mesh in the body frame, metres (convex == false)
  double margin = 0.0;                             ///< m
};

/// The convex hull of `points` with its edge graph (Bullet's btConvexHullComputer, exact arithmetic).
PreparedBody::Hull convex_hull_graph(const Vertices& points);
/// The index of the hull vertex farthest along `d`, climbing the edge graph from vertex `start`: on a
/// convex polytope a vertex no neighbour beats along d is the farthest of all (the simplex method's
/// argument), so this is the full scan's answer (the same value; on ties perhaps another vertex) in
/// about sqrt(n) steps from anywhere, or a few from a nearby direction's answer (hull_support's start).
int climb_support(const PreparedBody::Hull& hull, const Eigen::Vector3d& d, int start);
/// The hull vertex farthest along `d` (d != 0): climb_support from the start the cube map holds for d's
/// cell, a move or two on a hull of hundreds of vertices. Stateless, so any thread may ask.
int hull_support(const PreparedBody::Hull& hull, const Eigen::Vector3d& d);

/// Convex parts (closed, outward; e.g. a hand link's), mass properties of their union's mesh `whole`.
PreparedBody prepare_convex_parts(const std::vector<TriangleMesh>& parts, const TriangleMesh& whole,
                                  double density_kg_m3, double margin_mm);
/// A closed object mesh: one convex hull when convexity_defect(mesh) <= convex_tolerance_mm, else GImpact.
PreparedBody prepare_solid(const TriangleMesh& mesh, double density_kg_m3, double margin_mm,
                           double convex_tolerance_mm);

class BulletWorld {
 public:
  /// No gravity; `time_step` s, `iterations` solver iterations per step. `skip_separated` false: every
  /// convex pair runs Bullet's narrow phase every step (the same results; for tests).
  BulletWorld(double time_step, int iterations, bool skip_separated = true);
  ~BulletWorld();
  BulletWorld(const BulletWorld&) = delete;
  BulletWorld& operator=(const BulletWorld&) = delete;

  /// Adds a body whose source frame is at `pose` (world, mm); static (mass 0) unless `dynamic`.
  /// Bullet multiplies two bodies' friction coefficients, so give the object 1 and each link its
  /// table value to get the table's pair value. Collides with bodies whose group is in `mask`.
  /// `kinematic` (with dynamic false): a body moved by set_pose, which pushes what it touches and what
  /// hangs from it on a hinge with the speed of its motion (Bullet's kinematic object).
  int add_body(const PreparedBody& body, const Eigen::Isometry3d& pose, bool dynamic, double friction, int group,
               int mask, bool kinematic = false);
  /// Moves a kinematic body's source frame to `pose` (world, mm) for the next step; its velocity over
  /// that step is the motion from where it was. \throws std::invalid_argument for any other body.
  void set_pose(int body, const Eigen::Isometry3d& pose);
  /// Gravity on every dynamic body, m/s^2, world frame (none until set), except those given their own.
  void set_gravity(const Eigen::Vector3d& g);
  /// This body's own gravity, m/s^2, from now on (set_gravity no longer changes it).
  void set_body_gravity(int body, const Eigen::Vector3d& g);
  /// Restrict a body's motion: linear and angular factors per world axis (0 locks that axis).
  void set_factors(int body, const Eigen::Vector3d& linear, const Eigen::Vector3d& angular);
  /// A hinge about the z axis of `joint_frame` (world, mm, at the bodies' current poses), angle 0 now;
  /// the child's turn relative to the parent about +z is limited to [lo, hi] rad (lo <= 0 <= hi).
  int add_hinge(int parent, int child, const Eigen::Isometry3d& joint_frame, double lo, double hi);
  /// New limits for the child's turn since the hinge was added (lo <= hi, rad).
  void set_hinge_limits(int hinge, double lo, double hi);
  /// A velocity motor on the hinge: drives the child's turn about +z toward `velocity` (rad/s) with at
  /// most `max_torque` (N m); the reaction acts on the parent.
  void set_hinge_motor(int hinge, double velocity, double max_torque);
  /// The hinge's z axis in the world, now (unit).
  Eigen::Vector3d hinge_axis(int hinge) const;
  /// The child's turn relative to the parent about the hinge's +z since it was added, rad.
  double hinge_angle(int hinge) const;
  int hinge_parent(int hinge) const;
  int hinge_child(int hinge) const;

  /// A slider along the z axis of `joint_frame` (world, mm, at the bodies' current poses), no turn about
  /// it, position 0 now; the child's travel relative to the parent along +z is limited to [lo, hi] mm.
  int add_slider(int parent, int child, const Eigen::Isometry3d& joint_frame, double lo, double hi);
  /// A velocity motor on the slider: drives the child along +z toward `velocity` (mm/s) with at most
  /// `max_force` (N); the reaction acts on the parent.
  void set_slider_motor(int slider, double velocity, double max_force);
  /// The child's travel relative to the parent along the slider's +z since it was added, mm.
  double slider_position(int slider) const;
  /// The slider's axis (its joint frame's z) in the world, now (unit).
  Eigen::Vector3d slider_axis(int slider) const;

  /// A hinge (slider false) or a slider, and the ratio of its motion to a common DOF's.
  struct JointRef {
    bool slider = false;
    int index = -1;
    double ratio = 1.0;
  };
  /// Couples two joints as a linkage does (one motor driving two fingers, a URDF mimic joint): their
  /// motions divided by their ratios stay equal, a one-row constraint on the two children (rad or mm
  /// each; a slider's travel in mm). The joints' parents must be fixed or kinematic bodies: their
  /// motion enters as a known velocity. \throws std::invalid_argument when a parent is dynamic.
  void couple(const JointRef& a, const JointRef& b);

  /// Force (N) at the centre of mass / torque (N m), world frame, for the next step only.
  void apply_force(int body, const Eigen::Vector3d& force);
  void apply_torque(int body, const Eigen::Vector3d& torque);
  void step();

  bool is_dynamic(int body) const;
  /// The body's source frame pose in the world, mm.
  Eigen::Isometry3d pose(int body) const;
  Eigen::Vector3d center_of_mass(int body) const;  ///< world, mm
  double kinetic_energy(int body) const;           ///< J
  /// True when every dynamic body moves slower than `speed_mm_s` (its centre of mass) and turns slower
  /// than `spin_rad_s`, now.
  bool at_rest(double speed_mm_s, double spin_rad_s) const;
  /// True when some contact point between `body` and any other body is closer than `distance_mm`.
  bool touching(int body, double distance_mm) const;
  int num_bodies() const;
  /// Convex-pair narrow-phase queries skipped so far as provably beyond contact reach.
  long skipped_queries() const;
  struct ContactPoint {
    int a = -1, b = -1;                                     // bodies
    double distance = 0.0;                                  // mm, negative when overlapping
    Eigen::Vector3d on_b = Eigen::Vector3d::Zero();         // world, mm
    Eigen::Vector3d normal_on_b = Eigen::Vector3d::Zero();  // world, unit, from b toward a
  };
  /// Every contact point Bullet keeps now (from the last step's collision detection).
  std::vector<ContactPoint> contacts() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sqgrasp::detail
