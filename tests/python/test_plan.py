"""Planning: the ascent finds known maxima, respects the constraints, keeps distinct candidates;
plan_and_test with a stand-in tester (and the real one when it exists); `sqgrasp plan`."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sqgrasp
from sqgrasp import learn, sampling
from sqgrasp import planner as plan
from sqgrasp.cli import main
from sqgrasp.learn import GraspQualityModel, RBFExpansion


def xb(eta: float, omega: float, roll: float, spread: float) -> np.ndarray:
    """The grasp part of Table I for a direction at (eta, omega) on the unit sphere."""
    return np.array([math.cos(eta) * math.cos(omega), math.cos(eta) * math.sin(omega), math.sin(eta),
                     math.cos(roll), math.sin(roll), math.cos(spread), math.sin(spread)])


SHAPE = np.array([0.6, 0.5])
A = xb(0.6, 0.7, 1.0, 0.8)
B = xb(1.2, 0.2, 4.0, 0.3)
C = xb(0.7, 0.9, 1.4, 0.7)


@pytest.fixture(scope="module")
def expansion() -> RBFExpansion:
    centers = np.array([np.r_[SHAPE, A], np.r_[SHAPE + 0.1, B], np.r_[SHAPE, C]])
    return RBFExpansion.from_centers(centers, [1.0, 0.6, -0.4], intercept=0.05, gamma=2.0)


def reference_max(f: RBFExpansion, starts: int = 40) -> tuple[float, np.ndarray]:
    """The constrained maximum by L-BFGS-B over (eta, omega, roll, spread) from random starts."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(0)
    best = None
    for _ in range(starts):
        p0 = [rng.uniform(0, math.pi / 2), rng.uniform(0, math.pi / 2), rng.uniform(0, 2 * math.pi),
              rng.uniform(0, math.pi / 2)]
        r = minimize(lambda p: -f.value(xb(*p)), p0, method="L-BFGS-B",
                     bounds=[(0, math.pi / 2), (0, math.pi / 2), (None, None), (0, math.pi / 2)],
                     options={"ftol": 1e-15, "gtol": 1e-12})
        if best is None or r.fun < best.fun:
            best = r
    return -float(best.fun), xb(*best.x)


def check_valid(g: plan.PlannedGrasp, e1: float, e2: float) -> None:
    u = g.features[2:5]
    assert g.features[0] == e1 and g.features[1] == e2
    assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-12) and np.all(u >= 0)
    assert np.hypot(*g.features[5:7]) == pytest.approx(1.0, abs=1e-12)
    assert np.hypot(*g.features[7:9]) == pytest.approx(1.0, abs=1e-12)
    assert 0 <= g.spread <= math.pi / 2 and 0 <= g.roll < 2 * math.pi
    assert -1e-12 <= g.eta <= math.pi / 2 + 1e-12 and -1e-12 <= g.omega <= math.pi / 2 + 1e-12
    sq = sqgrasp.Superquadric(e1, e2)
    assert sq.inside_outside(g.point) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(g.point / np.linalg.norm(g.point), u, atol=1e-9)
    np.testing.assert_allclose(g.normal, sq.normal(g.eta, g.omega), atol=1e-9)


def test_ascent_finds_the_known_maximum(expansion) -> None:
    fmax, xmax = reference_max(expansion.condition(SHAPE))
    g = plan.plan_grasp(expansion, *SHAPE)
    assert g.converged and g.iterations < 2000 and g.seed_index == 0
    assert g.predicted_quality == pytest.approx(fmax, abs=1e-9)
    np.testing.assert_allclose(g.features[2:], xmax, atol=1e-4)
    assert g.predicted_quality >= g.seed_quality
    check_valid(g, *SHAPE)


def test_distinct_candidates(expansion) -> None:
    gs = plan.plan_grasps(expansion, *SHAPE, candidates=3)
    assert len(gs) == 2  # two local maxima (near A and near B), the third seed climbs to the first
    assert gs[0].predicted_quality > gs[1].predicted_quality
    assert np.linalg.norm(gs[0].features - gs[1].features) > 0.5
    assert {g.seed_index for g in gs} == {0, 1}
    for g in gs:
        check_valid(g, *SHAPE)


def test_constraints_on_the_boundary() -> None:
    center = np.r_[SHAPE, -0.3, 0.5, 0.8, 3.0, 4.0, math.cos(2.2), math.sin(2.2)]  # Ux < 0, spread > pi/2
    f = RBFExpansion.from_centers(center[None, :], [0.5], 0.0, 1.0)
    g = plan.plan_grasp(f, *SHAPE)
    check_valid(g, *SHAPE)
    np.testing.assert_allclose(g.features[2:5], np.array([0, 0.5, 0.8]) / math.hypot(0.5, 0.8), atol=1e-6)
    assert g.spread == pytest.approx(math.pi / 2, abs=1e-9)
    assert g.roll == pytest.approx(math.atan2(4.0, 3.0), abs=1e-6)
    np.testing.assert_allclose(plan.project_grasp_part(center[2:])[:3], g.features[2:5], atol=1e-6)
    # the projection: nearest arc end, axis when no component is positive
    p = plan.project_grasp_part(np.array([[-1, -2, -0.5, 0, 0, -1, -0.01], [0.1, 0, 0, 1, 1, -0.5, -0.9]]))
    np.testing.assert_allclose(p[0, :3], [0, 0, 1])
    np.testing.assert_allclose(p[0, 3:5], [1, 0])  # zero roll vector -> roll 0
    np.testing.assert_allclose(p[0, 5:], [0, 1], atol=1e-15)  # angle ~ -pi: pi/2 is nearer than 0
    np.testing.assert_allclose(p[1, 5:], [1, 0], atol=1e-15)  # angle ~ -2.1: 0 is nearer
    np.testing.assert_allclose(p[1, 3:5], [2 ** -0.5, 2 ** -0.5])


def test_fitted_model_recovers_interior_maximum() -> None:
    star = xb(0.5, 0.6, 2.0, 0.9)
    proto = sampling.SamplingProtocol("syn", ((1.0, 1.0), (0.6, 0.5)), sampling.random_positions(200, 1, octant=True),
                                      5, seed=0)
    X = proto.sample().features()
    y = 0.3 * np.exp(-1.5 * np.sum((X[:, 2:] - star) ** 2, axis=1))
    model = GraspQualityModel(epsilon=0.005, gamma=0.5).fit(X, y)
    g = plan.plan_grasp(model, 0.6, 0.5)
    assert np.linalg.norm(g.features[2:] - star) < 0.03
    assert g.predicted_quality == pytest.approx(0.3, abs=0.02)
    assert g.time_s > 0.0  # measured (the paper's "under a second" is a benchmark figure, not asserted here)
    check_valid(g, 0.6, 0.5)
    for k in (1, 4):
        for c in plan.plan_grasps(model, 1.3, 1.6, candidates=k):
            check_valid(c, 1.3, 1.6)
    # The paper's plan (one ascent from the best seed) is always among several candidates, bit for bit,
    # so their best simulated one is never worse than it.
    for shape in ((0.6, 0.5), (1.3, 1.6), (1.0, 1.0)):
        paper = plan.plan_grasp(model, *shape)
        many = plan.plan_grasps(model, *shape, candidates=5)
        assert sum(np.array_equal(c.features, paper.features) for c in many) == 1
        assert [c.predicted_quality for c in many] == sorted((c.predicted_quality for c in many), reverse=True)


class FakeTester:
    """Stands in for sqgrasp.GraspTester: quality = Uy of the grasp, so the best simulated is not always
    the best predicted."""

    def __init__(self, e1: float, e2: float) -> None:
        self.shape = (e1, e2)
        self.calls: list[int] = []

    def test_many(self, points, normals, rolls, spreads):
        points = np.asarray(points)
        assert points.shape[1] == 3 and np.asarray(normals).shape == points.shape
        assert len(rolls) == len(spreads) == len(points)
        self.calls.append(len(points))
        return {"quality": points[:, 1] / np.linalg.norm(points, axis=1), "status": ["ok"] * len(points)}


def test_plan_and_test_with_a_stand_in(expansion) -> None:
    made: list[FakeTester] = []

    def factory(e1: float, e2: float) -> FakeTester:
        made.append(FakeTester(e1, e2))
        return made[-1]

    res = plan.plan_and_test(expansion, *SHAPE, candidates=3, tester_factory=factory)
    assert made[0].shape == tuple(SHAPE) and made[0].calls == [2]
    assert len(res.candidates) == 2
    sims = [c.simulated_quality for c in res.candidates]
    assert res.simulated_quality == max(sims) and res.status == "ok"
    assert res.grasp is res.candidates[int(np.argmax(sims))].grasp
    assert res.predicted_quality == res.grasp.predicted_quality
    assert set(res.timings) == {"plan_s", "tester_s", "simulate_s", "total_s"}
    one = plan.plan_and_test(expansion, *SHAPE, candidates=1, tester_factory=factory)
    assert len(one.candidates) == 1 and made[-1].calls == [1]
    assert sqgrasp.plan_and_test is plan.plan_and_test

    class Bad:
        def test_many(self, *a):
            return {"quality": np.zeros(5)}

    with pytest.raises(ValueError, match="qualities"):
        plan.plan_and_test(expansion, *SHAPE, candidates=1, tester_factory=lambda a, b: Bad())


def test_plan_errors(expansion) -> None:
    with pytest.raises(ValueError, match="e1"):
        plan.plan_grasp(expansion, 0.0, 1.0)
    with pytest.raises(ValueError, match="e2"):
        plan.plan_grasp(expansion, 1.0, 2.1)
    with pytest.raises(ValueError, match="not fitted"):
        plan.plan_grasp(GraspQualityModel(), 1.0, 1.0)
    with pytest.raises(ValueError, match="9"):
        plan.plan_grasp(RBFExpansion.from_centers(np.ones((2, 5)), [1, 1]), 1.0, 1.0)
    with pytest.raises(TypeError, match="model"):
        plan.plan_grasp("model.joblib", 1.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="candidates"):
        plan.plan_grasps(expansion, 1.0, 1.0, candidates=0)
    flat = GraspQualityModel().fit(np.random.default_rng(0).random((30, 9)), np.full(30, 0.1))
    with pytest.raises(ValueError, match="no support vectors"):
        plan.plan_grasp(flat, 1.0, 1.0)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> str:
    g = sampling.paper_protocol(shapes=[(0.3, 1.0), (1.0, 1.0), (1.7, 1.7)], n_per_position=20).sample()
    X = g.features()
    y = 0.2 * np.exp(-2 * (X[:, 4] - 0.5) ** 2) + 0.05 * X[:, 8]
    r = learn.train_model(X, y, n_best=100, n_test=10)
    return str(learn.save_model(r.model, tmp_path_factory.mktemp("m") / "model.joblib"))


def test_cli_plan(model_file, tmp_path, capsys) -> None:
    assert main(["plan", model_file, "--e1", "0.6", "--e2", "0.5", "--candidates", "3"]) == 0
    out = capsys.readouterr().out
    assert "<- chosen" in out and "predicted" in out
    assert main(["plan", model_file, "--e1", "0.6", "--e2", "0.5", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)
    # The default is 5 candidates, with or without --simulate (the paper's single ascent among them).
    assert 1 <= len(rows) <= 5 and sum(r["chosen"] for r in rows) == 1
    assert all(0 <= r["spread_deg"] <= 90 for r in rows)
    assert main(["plan", model_file, "--e1", "0.6", "--e2", "0.5", "--json", "--candidates", "1"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 1
    assert main(["plan", model_file, "--e1", "2.5", "--e2", "0.5"]) == 2
    assert "e1 = 2.5" in capsys.readouterr().err
    junk = tmp_path / "junk.joblib"
    junk.write_text("hello")
    assert main(["plan", str(junk), "--e1", "1", "--e2", "1"]) == 2
    assert "not a sqgrasp model" in capsys.readouterr().err
    if not hasattr(sqgrasp, "GraspTester"):
        assert main(["plan", model_file, "--e1", "1", "--e2", "1", "--simulate"]) == 2
        assert "GraspTester" in capsys.readouterr().err


def test_plan_and_test_real_tester(model_file) -> None:
    if not (hasattr(sqgrasp, "GraspTester") and hasattr(sqgrasp, "barrett_hand")):
        pytest.skip("sqgrasp.GraspTester is not in this build yet")
    model = learn.load_model(model_file)
    res = sqgrasp.plan_and_test(model, 1.0, 1.0, candidates=2)
    assert 1 <= len(res.candidates) <= 2
    assert np.isfinite(res.simulated_quality) and res.simulated_quality >= 0
    assert all(c.status in sqgrasp.STATUS_NAMES for c in res.candidates)  # names, not codes
    assert res.timings["total_s"] > 0
