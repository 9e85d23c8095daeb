"""Dynamic validation from Python (GraspTester.validate): a power grasp on the sphere holds in all six
directions, a grasp that never closed is not run and one on nothing never holds, one grasp and a batch
agree, threads=1 and 2 give the same bits, and bad parameters are refused by name."""

from __future__ import annotations

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.dynamics import OUTCOME_NAMES, DynamicsOptions


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


@pytest.fixture(scope="module")
def sphere_tester(hand):
    return sqgrasp.GraspTester(hand, Superquadric(1.0, 1.0).mesh(), object_material="metal")


def test_sphere_power_grasp_holds(sphere_tester) -> None:
    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 1.0)  # palm on it, three fingers around it
    assert g.ok and {"palm", "finger1_distal", "finger2_distal", "thumb_distal"} <= set(g.links_in_contact)
    v = sphere_tester.validate(g)
    assert v.outcome_names == ["held"]
    assert bool(v.held[0]) and v.phase_names == ["-z"]
    assert v.displacement[0] < 20.0
    # mass = 1,000 kg/m^3 x the mesh's volume (inscribed in the 90 mm ball, so a little under 3.05 kg)
    assert 0.98 * 3.0536 < v.mass < 3.0536


def test_batch_matches_single_and_threads_agree(sphere_tester) -> None:
    eta = np.array([0.0, 0.4, -0.6, 1.2, 0.0])
    omega = np.array([0.0, 1.0, 2.5, -2.0, 0.7])
    sq = Superquadric(1.0, 1.0)
    pts, nrm = sq.surface_point(eta, omega), sq.normal(eta, omega)
    b = sphere_tester.test_many(pts, nrm, np.linspace(0, 2, 5), np.linspace(0, 1.5, 5), threads=1)
    one = sphere_tester.validate(b, threads=1, phase_time=0.2)
    two = sphere_tester.validate(b, threads=2, phase_time=0.2)
    for name in ("outcome", "phase", "steps", "displacement", "rotation_deg", "settle_displacement"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    single = sphere_tester.validate(sphere_tester.test(pts[2], nrm[2], 1.0, 0.75), phase_time=0.2)
    assert single.outcome[0] == one.outcome[2]
    assert single.displacement[0] == one.displacement[2]


def test_not_ok_grasps_are_not_run(sphere_tester) -> None:
    # An approach that misses the object (the palm placed beside it, pointing past it) is not validated.
    b = sphere_tester.test_many(np.array([[300.0, 300.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]), np.zeros(1),
                                np.zeros(1))
    assert b.status_names != ["ok"]
    v = sphere_tester.validate(b)
    assert v.outcome_names == ["not_run"] and not v.held[0]


def test_bad_parameters_are_refused_by_name(sphere_tester) -> None:
    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 0.0)
    with pytest.raises(ValueError, match="density"):
        sphere_tester.validate(g, density=-1.0)
    with pytest.raises(ValueError, match="time_step"):
        sphere_tester.validate(g, time_step=0.0)
    with pytest.raises(ValueError, match="protocol.*six_axis, lift, shake"):
        sphere_tester.validate(g, protocol="wobble")
    with pytest.raises(ValueError, match="link_mass_ratio"):
        sphere_tester.validate(g, link_mass_ratio=-1.0)
    with pytest.raises(ValueError, match="shake_frequency"):
        sphere_tester.validate(g, protocol="shake", shake_frequency=0.0)
    with pytest.raises(TypeError, match="shake_cycles"):
        sphere_tester.validate(g, protocol="shake", shake_cycles=1.5)
    with pytest.raises(TypeError, match="unknown parameters"):
        sphere_tester.validate(g, densty=1.0)
    with pytest.raises(ValueError, match="threads"):
        sphere_tester.validate(g, threads=0)
    with pytest.raises(TypeError):
        sphere_tester.validate("not a result")


def test_options_mirror_the_core() -> None:
    o = DynamicsOptions()
    assert o.protocol == "six_axis" and o.density == 1000.0 and o.time_step > 0
    assert OUTCOME_NAMES == ("held", "slipped", "lost_contact", "unstable_start", "not_run")


# ------------------------------------------------------------------------------ test_many(validate=...)

def _three_grasps():
    # the sphere power grasp, a second grasp on the sphere, and one that misses it (not ok: not run)
    pts = np.array([[90.0, 0.0, 0.0], [0.0, 0.0, 90.0], [300.0, 300.0, 0.0]])
    nrm = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    return pts, nrm, np.array([0.0, 0.5, 0.0]), np.array([1.0, 0.3, 0.0])


def test_test_many_validate_adds_the_columns(sphere_tester) -> None:
    pts, nrm, rolls, spreads = _three_grasps()
    plain = sphere_tester.test_many(pts, nrm, rolls, spreads, threads=1)
    assert plain.held is None and plain.dyn_outcome is None and plain.dyn_displacement is None
    b = sphere_tester.test_many(pts, nrm, rolls, spreads, threads=1, validate={"phase_time": 0.2})
    # the kinematic results are those of a run without validation, bit for bit
    for name in ("status", "quality", "palm_pose", "joints", "dofs", "num_contacts", "link_mask"):
        np.testing.assert_array_equal(getattr(b, name), getattr(plain, name))
    assert b.status_names[0] == "ok" and b.status_names[2] != "ok"
    v = sphere_tester.validate(plain, threads=1, phase_time=0.2)
    assert b.dyn_outcome.tolist() == v.outcome_names
    np.testing.assert_array_equal(b.held, v.held)
    assert b.held.dtype == bool and bool(b.held[0]) and not b.held[2]
    assert b.dyn_outcome[0] == "held" and b.dyn_outcome[2] == "not_run"
    assert b.dyn_displacement[0] == v.displacement[0] and np.isnan(b.dyn_displacement[2])
    assert b.dynamics.options.phase_time == 0.2
    # a protocol name and DynamicsOptions give the same as the equivalent dict
    by_name = sphere_tester.test_many(pts[:1], nrm[:1], rolls[:1], spreads[:1], threads=1, validate="six_axis")
    by_opts = sphere_tester.test_many(pts[:1], nrm[:1], rolls[:1], spreads[:1], threads=1,
                                      validate=DynamicsOptions())
    assert by_name.dyn_outcome.tolist() == by_opts.dyn_outcome.tolist() == ["held"]
    assert by_name.dyn_displacement[0] == by_opts.dyn_displacement[0]


def test_test_many_refuses_bad_validate_by_name(sphere_tester) -> None:
    pts, nrm, rolls, spreads = _three_grasps()
    cases = [("wobble", ValueError, r"validate = 'wobble' is not a protocol: allowed None, 'six_axis'"),
             (3, TypeError, r"validate must be None, a protocol name .* got int 3"),
             (True, TypeError, r"validate must be None.* got bool True"),
             ({"densty": 1.0}, ValueError, r"validate = .*unknown fields \['densty'\]: allowed protocol, density"),
             ({"density": -1.0}, ValueError, r"validate = .*density = -1 is out of range"),
             ({"protocol": "wobble"}, ValueError, r"validate = .*protocol = 'wobble' is not a protocol")]
    for value, exc, msg in cases:
        with pytest.raises(exc, match=msg):
            sphere_tester.test_many(pts, nrm, rolls, spreads, validate=value)


def test_lift_protocol_holds_the_sphere_power_grasp(sphere_tester) -> None:
    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 1.0)
    v = sphere_tester.validate(g, protocol="lift", rest_time=0.0)  # every phase its full time
    assert v.options.protocol == "lift" and v.options.lift_height == 100.0
    assert v.outcome_names == ["held"] and v.phase_names == ["hold"] and v.displacement[0] < 20.0
    assert v.steps[0] == 150 + 275 + 250  # settle, the 0.55 s climb, the 0.5 s hold (2 ms steps)
    # by default the settle and the hold end once at rest for 0.02 s: the climb still runs in full
    early = sphere_tester.validate(g, protocol="lift")
    assert early.options.rest_time == 0.02 and early.outcome_names == ["held"]
    assert 275 + 2 * 11 <= early.steps[0] < v.steps[0]
    with pytest.raises(ValueError, match=r"rest_speed = 0 is out of range"):
        sphere_tester.validate(g, protocol="lift", rest_speed=0.0)
    # the same through test_many; a miss is not run
    pts, nrm, rolls, spreads = _three_grasps()
    b = sphere_tester.test_many(pts[[0, 2]], nrm[[0, 2]], rolls[[0, 2]], spreads[[0, 2]], validate="lift")
    assert b.dyn_outcome.tolist() == ["held", "not_run"] and b.dynamics.phase_names == ["hold", ""]
    with pytest.raises(ValueError, match="lift_speed"):
        sphere_tester.validate(g, protocol="lift", lift_speed=0.0)
    with pytest.raises(ValueError, match="protocol.*six_axis, lift, shake"):
        sphere_tester.validate(g, protocol="lift_and_drop")


def test_shake_protocol_holds_the_sphere_power_grasp(sphere_tester) -> None:
    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 1.0)
    v = sphere_tester.validate(g, protocol="shake", rest_time=0.0)  # every phase its full time
    assert v.options.shake_cycles == 2 and v.options.shake_frequency == 3.0 and v.options.link_mass_ratio == 1.0
    assert v.outcome_names == ["held"] and v.phase_names == ["twist"] and v.displacement[0] < 20.0
    assert v.steps[0] == 150 + 275 + 250 + 2 * 334  # then the shake and the twist, 2/3 s each
    # with no vertical travel the shake passes; a stronger twist than the grasp's friction can follow turns
    # the sphere out of the hand in the twist
    hard = sphere_tester.validate(g, protocol="shake", shake_amplitude=0.0, shake_angle=1.5, shake_frequency=6.0,
                                  shake_cycles=4)
    assert hard.outcome_names == ["slipped"] and hard.phase_names == ["twist"], (hard.outcome_names, hard.phase_names)


# ------------------------------------------------------------------------- the recorded trajectory, pictured

def test_trajectory_is_the_same_run_recorded(sphere_tester) -> None:
    from sqgrasp.dynamics import trajectory

    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 1.0)
    plain = sphere_tester.validate(g, phase_time=0.1)
    t = trajectory(sphere_tester, g, phase_time=0.1, every=20)
    assert t.result.outcome_names == plain.outcome_names == ["held"]
    assert t.result.displacement[0] == plain.displacement[0] and t.result.steps[0] == plain.steps[0]
    assert len(t) == 1 + int(np.ceil(plain.steps[0] / 20))
    np.testing.assert_allclose(t.object_poses()[0], np.eye(4), atol=1e-9)  # starts where the tester left it
    assert t.time[0] == 0.0 and np.all(np.diff(t.time) > 0)
    assert t.time[-1] == pytest.approx(plain.steps[0] * 0.002)
    assert t.phase_names[0] == "settle" and t.phase_names[-1] == "-z"
    assert t.displacement()[-1] < 20.0
    with pytest.raises(ValueError, match="every"):
        trajectory(sphere_tester, g, every=0)
    miss = sphere_tester.test_many(np.array([[300.0, 300.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]), np.zeros(1),
                                   np.zeros(1))
    with pytest.raises(ValueError, match="did not end ok"):
        trajectory(sphere_tester, miss, 0)
    with pytest.raises(TypeError, match="index is required"):
        trajectory(sphere_tester, miss)


def test_render_validation_draws_a_strip_that_shows_the_slip(sphere_tester, tmp_path) -> None:
    import matplotlib.image as mpimg

    from sqgrasp.dynamics import trajectory
    from sqgrasp.viz import render_validation

    g = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, 1.0)
    slip = trajectory(sphere_tester, g, friction_scale=0.0, finger_torque=0.0, every=10)  # nothing holds it
    assert slip.result.outcome_names != ["held"] and slip.displacement()[-1] > 5.0
    out = render_validation(slip, tmp_path / "v" / "slip.png", frames=4, width=120, height=100)
    img = mpimg.imread(out)
    assert img.shape[:2] == (100 + 24 + 18, 4 * 120)
    frame = lambda j: img[24:124, 120 * j:120 * (j + 1), :3]  # noqa: E731
    assert np.abs(frame(0) - frame(3)).max() > 0.2  # the object moved between the first and the last frame
    with pytest.raises(TypeError, match="Trajectory"):
        render_validation(g, tmp_path / "x.png")
    with pytest.raises(ValueError, match="frames"):
        render_validation(slip, tmp_path / "x.png", frames=1)


def test_parallel_jaw_hand_holds_a_box_until_its_grip_force_is_too_small() -> None:
    """The Panda's prismatic jaws (one DOF: coupled) hold a 40 x 50 x 60 mm box squeezed across its 40 mm
    sides in every direction with the default 20 N per jaw, and let it slip at a force below
    W / (2 mu) (Coulomb, rubber pads on metal); results are the same on 1 and 2 threads."""
    import trimesh

    box = trimesh.creation.box((40.0, 50.0, 60.0))
    t = sqgrasp.GraspTester(sqgrasp.hand("panda"), box, object_material="metal")
    # the palm below the box, approaching +z, the jaws closing along x on the 40 mm sides
    pts = np.array([[0.0, 0.0, -30.0], [0.0, 10.0, -30.0], [5.0, 0.0, -30.0]])
    nrm = np.tile([0.0, 0.0, -1.0], (3, 1))
    b = t.test_many(pts, nrm, np.zeros(3), np.zeros(3), threads=1)
    assert (b.status == 0).all() and (b.quality > 0).all()
    one = t.validate(b, threads=1)
    two = t.validate(b, threads=2)
    assert one.held.all(), one.outcome_names
    assert np.array_equal(one.displacement, two.displacement) and np.array_equal(one.steps, two.steps)
    mu = float(sqgrasp.hand("panda").friction("metal").max())  # the rubber pads on metal
    weight = one.mass * 9.81
    weak = t.validate(b, threads=1, finger_force=0.5 * weight / (2 * mu))
    assert not weak.held.any() and set(weak.outcome_names) == {"slipped"}, weak.outcome_names
    with pytest.raises(ValueError, match=r"finger_force = -1 is out of range"):
        t.validate(b, finger_force=-1.0)
    with pytest.raises(ValueError, match=r"closed linkage"):
        robotiq = sqgrasp.GraspTester(sqgrasp.hand("robotiq_2f85"), box)
        robotiq.validate(robotiq.test(pts[0], nrm[0], 0.0, 0.0))
