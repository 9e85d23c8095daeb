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
    with pytest.raises(ValueError, match="protocol.*six_axis"):
        sphere_tester.validate(g, protocol="shake")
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
