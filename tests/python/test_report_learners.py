"""The report's learners section (issue 21): what it fits, scores and plans is what the learners and the
planner give on the same split, the single ascent is among the candidates, and the HTML shows it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from sqgrasp import learn, sampling
from sqgrasp.planner import default_tester_factory, plan_grasp
from sqgrasp.report_learners import learners_html, learners_section

FAST = {"gbt": {"max_iter": 20}, "mlp": {"max_iter": 100}}


@pytest.fixture(scope="module")
def section():
    X = sampling.paper_protocol(seed=0).sample().features()[::8]
    y = np.maximum(0.25 * np.exp(-3.0 * (X[:, 4] - 0.6) ** 2) * (0.6 + 0.4 * X[:, 8]) - 0.05 * X[:, 2], 0.0)
    trained = learn.train_model(X, y, n_best=40, n_test=5)
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        sec = learners_section(X, y, trained.selection, trained.model, [(0.6, 0.5)], learners=FAST)
    return X, y, trained, sec


def test_numbers_are_the_learners_own(section) -> None:
    X, y, trained, sec = section
    tr, te = trained.selection.train, trained.selection.test
    assert list(sec["learners"]) == ["svr", "gbt", "mlp"] and sec["n_train"] == len(tr) and sec["n_test"] == len(te)
    assert sec["learners"]["svr"]["test"] == trained.test_metrics and sec["learners"]["svr"]["fit_s"] is None
    tester = default_tester_factory(0.6, 0.5)
    with warnings.catch_warnings(), threadpool_limits(1):
        warnings.simplefilter("ignore")
        for name, params in FAST.items():
            m = learn.make_learner(name, **params).fit(X[tr], y[tr])  # the same fit, independently
            e = sec["learners"][name]
            assert e["test"] == learn.regression_metrics(y[te], m.predict(X[te]))
            g = plan_grasp(m, 0.6, 0.5)
            p = e["planned"]["0.6,0.5"]
            assert p["one_ascent"]["predicted"] == g.predicted_quality
            assert p["one_ascent"]["simulated"] == tester.test(g.point, g.normal, g.roll, g.spread).quality
            # the single ascent is one of the candidates, so the best predicted of them is at least as high
            assert p["best_predicted"]["predicted"] >= p["one_ascent"]["predicted"]
            assert e["fit_s"] > 0


def test_html(section) -> None:
    *_, sec = section
    page = learners_html(sec)
    assert page.count("<tr>") == 1 + 3 and "(above)" in page and "best predicted of 5" in page
    s = sec["learners"]["gbt"]["planned"]["0.6,0.5"]["one_ascent"]
    assert f"{s['simulated']:.3f} ({s['predicted']:.3f})" in page
    assert learners_html(None) == "" and learners_html({}) == ""
