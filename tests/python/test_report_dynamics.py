"""The report's "Does the grasp hold?" section (sqgrasp.report_dynamics): its counts agree with validating
the same grasps directly, its typical cases are what they claim (a force-closure grasp that fails, a
zero-epsilon grasp that holds, the best held), and bad sizes are refused by name."""

from __future__ import annotations

import numpy as np
import pytest

import sqgrasp
from sqgrasp.report_dynamics import DynamicsSectionConfig, _typical_cases, dynamics_html, dynamics_section


def test_counts_are_the_grasps_own() -> None:
    sec = dynamics_section(None, config=DynamicsSectionConfig(27, seed=3), threads=1)
    gs = sqgrasp.paper_protocol().sample()
    pick = np.sort(np.random.default_rng(3).choice(len(gs), size=27, replace=False))
    held = validated = fc_failed = 0
    for e1, e2 in sorted({(float(gs.e1[i]), float(gs.e2[i])) for i in pick}):
        idx = pick[(gs.e1[pick] == e1) & (gs.e2[pick] == e2)]
        t = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sqgrasp.Superquadric(e1, e2).mesh(), compute_volume=False)
        b = t.test_many(gs.points[idx], gs.normals[idx], gs.roll[idx], gs.spread[idx], threads=2)
        v = t.validate(b, threads=2)
        ok = b.status == 0
        held += int(v.held.sum())
        validated += int(ok.sum())
        fc_failed += int(np.sum(ok & (b.quality > 0) & ~v.held))
    assert (sec["held"], sec["validated"], sec["force_closure_failed"]) == (held, validated, fc_failed)
    assert "figures" not in sec
    page = dynamics_html(sec)
    assert "Does the grasp hold?" in page and page.count("<tr>") == 1 + len(sec["by_epsilon"])
    assert dynamics_html(None) == ""


def test_typical_cases_are_what_they_say() -> None:
    q = np.array([0.0, 0.1, 0.2, 0.3, 0.0, 0.5, 0.05])
    h = np.array([True, False, False, False, True, True, False])
    v = np.array([True, True, True, True, True, True, False])  # the last was not run
    disp = np.array([3.0, 9.0, 9.0, 9.0, 1.0, 0.5, 0.0])
    cases = _typical_cases(q, h, v, disp)
    assert cases == {"fc_fails": 2, "zero_holds": 4, "best_holds": 5}  # median of 0.1, 0.2, 0.3; least moved
    none = _typical_cases(q, np.zeros(7, bool), v, disp)
    assert none["zero_holds"] is None and none["best_holds"] is None


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"grasps": 0}, ValueError, r"grasps = 0 is out of range"),
    ({"grasps": 20_000}, ValueError, r"grasps = 20000 is out of range"),
    ({"grasps": 10, "protocol": "wobble"}, ValueError, r"protocol = 'wobble' is not a protocol"),
    ({"grasps": 2.5}, TypeError, r"grasps")])
def test_bad_sizes_are_refused(kwargs, exc, match) -> None:
    with pytest.raises(exc, match=match):
        DynamicsSectionConfig(**kwargs)
