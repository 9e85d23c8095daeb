/// \file dynamics.hpp
/// \brief Dynamic validation of a kinematic grasp in Bullet (issue 20): does the grasp hold the object
/// when its fingers squeeze with a limited torque and the object's weight pulls in each direction?
///
/// The world is the object's frame (mm at this API, metres inside Bullet). It starts from a
/// GraspResult's final palm pose and joint values: the object a free rigid body (mass from its enclosed
/// volume and a density, inertia from the closed mesh by exact polyhedral integrals); fixed: the palm,
/// every link whose joint does not close (the Barrett's knuckles: the spread is held) and, with
/// non_backdrivable, every link before its chain's last joint (the proximal links, held by the worm
/// drives); each chain's last link a dynamic body on a hinge with the model's joint limits, its motor
/// pushing it further closed with a limited torque.
/// Friction per link from the materials table the tester uses (GraspTester::link_friction()).
///
/// Protocol "six_axis" (the default; after MultiGripperGrasp's axis test): no gravity; a settle phase
/// with the fingers squeezing and no load, then the object's weight (mass x 9.81 m/s^2) as a force at
/// its centre of mass along +x, -x, +y, -y, +z, -z of the world in turn, each for `phase_time`.
/// Outcomes: held; slipped (in which load phase) when the object moves more than `max_displacement` or
/// turns more than `max_rotation` from its settled pose relative to the palm; lost_contact when no link
/// touches the object at the end of a phase; unstable_start when the squeeze alone moves it more than
/// `settle_displacement` / `settle_rotation`; not_run when the kinematic grasp did not end ok.
///
/// Protocol "lift" (after the BURG toolkit's and GraspIt!'s lift test): the same settle with no load
/// (the object resting as on a table while the fingers squeeze), then gravity (`gravity` m/s^2) along -z
/// of the world and the palm, with the links fixed to it, moving +z: `lift_height` (100 mm) at
/// `lift_speed` (200 mm/s), reached and left with `lift_acceleration` (4,000 mm/s^2, so the object is not
/// jerked by a jump in speed), then held still for `hold_time` (0.5 s); the fingers follow on their
/// hinges. Phases 1 "lift" (the climb) and 2 "hold"; the same outcomes and thresholds as six_axis
/// (slipped beyond `max_displacement` / `max_rotation` from the settled pose relative to the palm).
///
/// Protocol "shake" (after ACRONYM's and GraspDataGen's shake tests): the lift and hold, then the palm
/// shaken with the object at the top: phase 3 "shake", `shake_cycles` cycles of a vertical motion of
/// `shake_amplitude` (the palm's height over the top is amplitude x sin^2(pi f t), f = `shake_frequency`:
/// it starts and ends at rest; peak acceleration amplitude/2 x (2 pi f)^2, 4.4 m/s^2 at the defaults,
/// on top of gravity), then phase 4 "twist", the same cycles of a turn of up to `shake_angle` about the
/// world x axis through the object's centre of mass at the top (peak angular acceleration
/// angle/2 x (2 pi f)^2, 46 rad/s^2). Thresholds as in lift, from the settled pose relative to the palm.
///
/// The links' inertia: a finger's motor drives it through a high-ratio gear (the Barrett's worm drive),
/// so the inertia the joint feels is the motor's reflected one, far above the aluminium link's, and a
/// light link against a heavy object is also the mass ratio that Bullet's iterative solver resolves
/// worst (measured: with the links' own mass, 0.1 kg against the paper's 3 kg sphere, the held rate
/// moved from 13 % to 33 % on halving the time step; with link_mass_ratio 1 it moves by ~3 points).
/// So each moving link weighs at least `link_mass_ratio` x the object's mass (inertia scaled with it),
/// and no link feels gravity (the hand's drives carry its own weight).
///
/// Ending a phase at rest: a phase under a constant load (the settle, each six_axis direction, the
/// lift's hold) ends once every dynamic body has been still for `rest_time` (see DynamicsOptions);
/// measured on 500 of the paper's grasps a protocol, 2 outcomes of the 1,500 change against running every
/// phase in full, and a batch takes 3.5x less time. rest_time = 0 runs every phase in full.
///
/// Deterministic: fixed time step and solver iterations, one Bullet world per grasp, bodies added in
/// the same order, so the same inputs give the same bits on any thread count.
#pragma once

#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/grasp_tester.hpp"
#include "sqgrasp/hand.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <memory>
#include <string>
#include <vector>

namespace sqgrasp {

enum class DynamicsProtocol : int {
  SixAxis = 0,  ///< the weight along +x, -x, +y, -y, +z, -z in turn, no gravity otherwise
  Lift = 1,     ///< gravity -z, the palm lifted lift_height along +z, then held for hold_time
  Shake = 2,    ///< lift, hold, then a vertical shake and a twist about the world x axis
};
/// "six_axis", "lift", "shake".
const char* protocol_name(DynamicsProtocol p);
/// \throws std::invalid_argument naming the value and the allowed names.
DynamicsProtocol protocol_from_name(const std::string& name);

enum class DynamicOutcome : int {
  Held = 0,           ///< every load phase ended within the thresholds, with a link touching
  Slipped = 1,        ///< moved or turned past the thresholds under a load (DynamicsResult::phase says which)
  LostContact = 2,    ///< no hand link touches the object at the end of a phase
  UnstableStart = 3,  ///< the squeeze alone, with no load, moved the object past the settle thresholds
  NotRun = 4,         ///< the kinematic grasp did not end ok (nothing to validate)
};
/// "held", "slipped", "lost_contact", "unstable_start", "not_run".
const char* outcome_name(DynamicOutcome o);

/// The six load directions of "six_axis", in the order applied (phase 1 = +x ... phase 6 = -z).
const std::vector<Eigen::Vector3d>& six_axis_directions();

struct DynamicsOptions {
  DynamicsProtocol protocol = DynamicsProtocol::SixAxis;
  /// Object density, kg/m^3: 1,000 (water; plastics are 900-1,400): the paper's 180 mm sphere is then
  /// 3.05 kg. (The paper calls its objects metal for friction only; a solid 180 mm steel ball, 24 kg,
  /// is far beyond any hand.)
  double density = 1000.0;
  double hand_density = 2700.0;  ///< the hand's links, kg/m^3 (aluminium; a Barrett finger link ~0.1 kg)
  /// Each moving link's mass is at least this times the object's (its inertia scaled with it): the
  /// drive's reflected inertia, and a mass ratio Bullet's solver converges on (see the file comment).
  /// 0: the links' own mass from hand_density.
  double link_mass_ratio = 1.0;
  /// Torque limit of each finger's motor, N mm: 2,000 (2 N m; the Barrett BH8's fingertip force of up to
  /// ~20 N at a ~0.1 m lever). With 1 N m the paper's 3 kg sphere slipped in grasps that 2 N m holds.
  double finger_torque = 2000.0;
  /// Closing speed of each finger's motor, rad/s (a velocity motor limited to finger_torque). 0.8: about
  /// the Barrett's distal joint, which closes at 1/3 of the proximal's rate (GraspIt!'s coupling) and
  /// keeps that rate after breakaway, the hand closing in about 1 s (140 deg at the proximal joint,
  /// ~2.4 rad/s). It matters only while a finger moves freely (one that lost the object chases it).
  double finger_speed = 0.8;
  /// A prismatic joint's (a parallel jaw's) motor: force limit, N (20: the low end of parallel grippers'
  /// grip forces, 20-235 N for a Robotiq 2F-85, 70 N continuous for a Franka hand; as the Barrett's
  /// ~20 N fingertip), and closing speed, mm/s.
  double finger_force = 20.0;
  double finger_linear_speed = 50.0;
  /// The Barrett's drive (worm gear, breakaway clutch): the joints of a chain before its last joint hold
  /// where the tester stopped them (their links fixed), and the motor drives only the last (the distal)
  /// joint. False: every closing joint has its own motor. Either way the moving joints that one closing
  /// DOF drives in several chains (a parallel gripper's jaws on one DOF, a URDF mimic joint on another
  /// finger: one motor behind a linkage) keep their motions in their ratios (a coupling constraint; each
  /// still pushes with its own motor's limit): independent motors would let a load toward one jaw push
  /// the pair sideways until that jaw hit its open limit.
  bool non_backdrivable = true;
  double time_step = 1.0 / 500.0;                ///< s (fixed)
  int solver_iterations = 50;                    ///< sequential-impulse iterations per step (fixed)
  double settle_time = 0.3;                      ///< s of squeezing with no load before the first load phase
  double phase_time = 0.5;                       ///< s per load direction
  double gravity = 9.81;                         ///< m/s^2: the load is mass x gravity
  double max_displacement = 20.0;                ///< mm from the settled pose (relative to the palm): slipped beyond
  double max_rotation = 0.5235987755982988;      ///< rad (30 deg) from the settled pose: slipped beyond
  double settle_displacement = 5.0;              ///< mm during the settle: unstable start beyond
  double settle_rotation = 0.17453292519943295;  ///< rad (10 deg) during the settle: unstable start beyond
  double friction_scale = 1.0;                   ///< multiplies every link's friction (sensitivity studies)
  double contact_distance = 1.0;  ///< mm: a link this close to the object touches it (Bullet's contact points)
  double margin = 0.5;            ///< mm: Bullet's collision margin on every convex shape
  /// mm: the object is a convex hull shape when no vertex lies further than this outside any face's plane
  /// (convexity_defect), a GImpact triangle mesh otherwise.
  double convex_tolerance = 0.5;
  double lift_height = 100.0;               ///< mm the palm rises in "lift"
  double lift_speed = 200.0;                ///< mm/s, the palm's speed while rising in "lift"
  double lift_acceleration = 4000.0;        ///< mm/s^2 to reach lift_speed and to stop again
  double hold_time = 0.5;                   ///< s held still at the top in "lift"
  double shake_amplitude = 25.0;            ///< mm, the vertical shake's travel in "shake"
  double shake_angle = 0.2617993877991494;  ///< rad (15 deg), the twist's largest turn in "shake"
  double shake_frequency = 3.0;             ///< Hz of the shake and of the twist
  int shake_cycles = 2;                     ///< cycles of each
  /// A phase under a constant load (the settle, each six_axis direction, the lift's hold) ends early once
  /// every dynamic body (the object and the moving links) has moved slower than `rest_speed` and turned
  /// slower than `rest_spin` for `rest_time` on end: at rest under a constant load it stays at rest (a
  /// slip that could reach max_displacement within a phase accelerates at >= 2 x 20 mm / (0.5 s)^2 =
  /// 0.16 m/s^2, past 1 mm/s in 4 steps), and even a drift at the rest speeds moves it <= 0.5 mm and
  /// 0.3 deg in the rest of a 0.5 s phase. 0: every phase runs its full time. The climb, the shake and
  /// the twist always run in full (their load changes with time).
  double rest_time = 0.02;  ///< s (10 steps of 2 ms)
  double rest_speed = 1.0;  ///< mm/s
  double rest_spin = 0.01;  ///< rad/s
};

/// The shake's palm motion s seconds into phase 3 or 4 of "shake": its fraction of the full travel,
/// sin^2(pi f s) over `shake_cycles` cycles, 0 at both ends (at rest), 0 after them.
double shake_profile(const DynamicsOptions& o, double s);
/// Seconds each of the shake and the twist takes (shake_cycles / shake_frequency).
double shake_duration(const DynamicsOptions& o);

/// The palm's height (mm) t seconds into a lift of `o`: a trapezoidal speed profile (a triangular one when
/// lift_height is too short to reach lift_speed), lift_height from lift_duration(o) on.
double lift_offset(const DynamicsOptions& o, double t);
/// Seconds the climb of a lift of `o` takes.
double lift_duration(const DynamicsOptions& o);

/// \brief Range rules of DynamicsOptions, the one place they are written: density, hand_density > 0;
/// finger_torque, finger_force >= 0; finger_linear_speed in (0, 10000] mm/s; time_step in (0, 0.1]; solver_iterations
/// in [1, 10000]; settle_time, phase_time in [0, 100]; gravity >= 0; max_displacement, settle_displacement,
/// contact_distance > 0; max_rotation, settle_rotation in (0, pi]; friction_scale >= 0; margin in [0, 10];
/// convex_tolerance >= 0; every value finite; finger_speed in (0, 100]; lift_height in (0, 10000]; lift_speed,
/// lift_acceleration > 0; hold_time in [0, 100]; link_mass_ratio in [0, 1000]; shake_amplitude in [0, 1000] mm;
/// shake_angle in [0, pi/2]; shake_frequency in (0, 100] Hz; shake_cycles in [0, 1000]; rest_time in [0, 100] s;
/// rest_speed, rest_spin > 0. \throws std::invalid_argument naming the option, its value and the allowed range.
void validate(const DynamicsOptions& options);

struct DynamicsResult {
  DynamicOutcome outcome = DynamicOutcome::NotRun;
  /// Where it ended: -1 not run, 0 the settle; six_axis 1..6 the load phases (+x, -x, +y, -y, +z, -z), 6 when
  /// held; lift 1 the climb, 2 the hold, 2 when held; shake as lift, then 3 the shake, 4 the twist, 4 when held.
  int phase = -1;
  double displacement =
      0.0;                ///< mm, the object's centre of mass from its settled pose, relative to the palm, at the end
  double rotation = 0.0;  ///< rad, the object's turn from its settled pose relative to the palm, at the end
  double settle_displacement = 0.0;  ///< mm moved during the settle (from the kinematic pose)
  double settle_rotation = 0.0;      ///< rad turned during the settle
  double mass = 0.0;                 ///< kg, the object's
  int steps = 0;                     ///< simulation steps run (a run stops at the first failure)
  bool held() const { return outcome == DynamicOutcome::Held; }
};

/// One recorded state of a validation: the object's pose relative to the palm (palm^-1 x object, mm),
/// `time` s into the run, in `phase` (DynamicsResult::phase's codes).
struct TrajectoryPoint {
  double time = 0.0;
  int phase = 0;
  Eigen::Isometry3d object_in_palm = Eigen::Isometry3d::Identity();
};

namespace detail {
struct DynamicsModel;
}

/// \brief Dynamic validation bound to one hand and one object (shapes and mass properties prepared once;
/// immutable afterwards, so any number of threads may validate at once).
class DynamicValidator {
 public:
  /// `link_friction`: each hand link's friction against the object (GraspTester::link_friction()).
  /// Any hand: DH and general revolute joints are hinges about their axes, prismatic joints sliders
  /// along theirs (a force-limited velocity motor, finger_force and finger_linear_speed).
  /// \throws std::invalid_argument on bad options, a link_friction of the wrong size or negative, or an
  /// object mesh that encloses no volume.
  DynamicValidator(std::shared_ptr<const HandModel> hand, std::shared_ptr<const GraspObject> object,
                   std::vector<double> link_friction, DynamicsOptions options = {});
  /// The tester's hand, object and friction.
  explicit DynamicValidator(const GraspTester& tester, DynamicsOptions options = {});
  ~DynamicValidator();

  const DynamicsOptions& options() const { return options_; }
  double object_mass() const;     ///< kg
  bool object_is_convex() const;  ///< true: a convex hull shape; false: a GImpact triangle mesh

  /// Validate from a palm pose (object frame, mm) and joint values (rad), a GraspResult's final state.
  /// \throws std::invalid_argument on a joint vector of the wrong size or non-finite values.
  DynamicsResult validate(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints) const;
  /// The same run (the same bits), recording the object's pose relative to the palm at the start, after
  /// every `record_every` steps (>= 1) and at the end into `trajectory` (cleared first).
  DynamicsResult validate(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints, int record_every,
                          std::vector<TrajectoryPoint>& trajectory) const;
  /// A GraspResult: NotRun unless its status is Ok.
  DynamicsResult validate(const GraspResult& result) const;
  /// Many, on `threads` threads (0: hardware concurrency); `ok[i]` false gives NotRun for grasp i. Identical
  /// results for any thread count. A bad grasp is recorded as NotRun instead of throwing.
  std::vector<DynamicsResult> validate_many(const std::vector<Eigen::Isometry3d>& palm_poses,
                                            const std::vector<Eigen::VectorXd>& joints, const std::vector<char>& ok,
                                            int threads = 0) const;

 private:
  DynamicsResult run(const Eigen::Isometry3d& palm_pose, const Eigen::VectorXd& joints, int record_every,
                     std::vector<TrajectoryPoint>* trajectory) const;
  std::shared_ptr<const HandModel> hand_;
  std::shared_ptr<const GraspObject> object_;
  DynamicsOptions options_;
  std::unique_ptr<const detail::DynamicsModel> model_;
};

}  // namespace sqgrasp
