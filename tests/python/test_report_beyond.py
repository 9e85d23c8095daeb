"""The report's "Beyond the paper" section (issue 18): its curves are the runs' own best-so-far qualities
(recomputed independently here), monotone in the simulations spent, learned+search never below its learned
seeds and equal to sqgrasp.plan; a mesh is planned with the geometry prior (through its fit with both
transfers when a model is given); the HTML and the pictures show it; bad sizes are refused by name."""

from __future__ import annotations

import numpy as np
import pytest

import sqgrasp
from sqgrasp.planning import default_model, learned_seeds
from sqgrasp.report_beyond import STRATEGY_NAMES, BeyondConfig, beyond_html, beyond_section
from sqgrasp.search import random_grasps, search_grasps

CFG = BeyondConfig(40, (5, 10, 20, 40), 2, 100, False)


@pytest.fixture(scope="module")
def section(tmp_path_factory):
    root = tmp_path_factory.mktemp("beyond")
    objects = [("(0.6, 0.5)", sqgrasp.Superquadric(0.6, 0.5)),
               ("sphere mesh", sqgrasp.MeshObject(sqgrasp.Superquadric(1.0, 1.0).mesh()))]
    return root, objects, beyond_section(root, config=CFG, objects=objects, threads=2)


def test_curves_are_the_runs_own_and_monotone(section) -> None:
    _, objects, sec = section
    sq = objects[0][1]
    e = sec["objects"]["(0.6, 0.5)"]
    tester = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq)
    seeds, _ = learned_seeds(default_model(), sq, sq, 5)
    again = {"random": [random_grasps(tester, 40, s).history for s in range(2)],
             "search": [search_grasps(tester, 40, s).history for s in range(2)],
             "learned+search": [search_grasps(tester, 40, s, seeds).history for s in range(2)]}
    for name in STRATEGY_NAMES:
        want = [float(np.median([h[c - 1] for h in again[name]])) for c in CFG.checkpoints]
        assert e["curves"][name] == want, name
        assert e["final"][name] == [float(h[-1]) for h in again[name]]
    for label, entry in sec["objects"].items():
        for name in STRATEGY_NAMES:
            c = np.array(entry["curves"][name])
            assert len(c) == len(CFG.checkpoints) and np.all(np.diff(c) >= 0.0), (label, name, c)
            assert np.all((c >= 0.0) & (c < 1.5)), (label, name, c)
        assert 0.0 < entry["optimum"] < 1.5
        # the learned candidates are simulated first: from then on learned+search is never below them (a
        # superquadric's are the same for every seed; a mesh's geometry prior draws them per seed, and
        # `learned` is seed 0's)
        n = entry["learned"]["simulations"]
        if entry["kind"] == "superquadric":
            for c, v in zip(CFG.checkpoints, entry["curves"]["learned+search"]):
                if c >= n:
                    assert v >= entry["learned"]["quality"], (label, c)
        assert entry["final"]["learned+search"][0] >= entry["learned"]["quality"]


def test_learned_search_is_what_plan_returns(section) -> None:
    _, objects, sec = section
    g = sqgrasp.plan(objects[0][1], budget=40, seed=0)
    e = sec["objects"]["(0.6, 0.5)"]
    assert e["grasp"]["quality"] == g.simulated_quality == e["final"]["learned+search"][0]
    assert np.array_equal(e["grasp"]["point"], g.point) and e["grasp"]["roll"] == g.roll
    assert e["kind"] == "superquadric" and e["fit"] is None and e["learned"]["simulations"] == 5


def test_a_mesh_is_planned_as_plan_does_with_the_geometry_prior(section) -> None:
    _, objects, sec = section
    e = sec["objects"]["sphere mesh"]
    assert e["kind"] == "mesh" and e["learned"]["simulations"] == 10 and e["learned"]["transfers"] == []
    assert e["fit"] is None
    for s in range(CFG.seeds):
        assert e["final"]["learned+search"][s] == sqgrasp.plan(objects[1][1], budget=40, seed=s).simulated_quality


def test_a_mesh_is_planned_through_its_fit_for_a_given_model() -> None:
    objects = [("sphere mesh", sqgrasp.MeshObject(sqgrasp.Superquadric(1.0, 1.0).mesh()))]
    sec = beyond_section(None, config=BeyondConfig(20, (10, 20), 1, 50, False), objects=objects,
                         model=default_model("sqgrasp.axes.v1"), threads=2)
    e = sec["objects"]["sphere mesh"]
    assert e["kind"] == "mesh" and e["learned"]["simulations"] == 10 and e["learned"]["transfers"] == ["keep", "project"]
    assert abs(e["fit"]["e1"] - 1.0) < 0.2 and abs(e["fit"]["e2"] - 1.0) < 0.2  # the sphere's fit is a sphere
    assert np.allclose(e["fit"]["semi_axes"], 90.0, rtol=0.05)


def test_pictures_and_html(section) -> None:
    import matplotlib.image as mpimg

    root, _, sec = section
    figs = sec["figures"]
    assert set(figs) == {"curves", "grasp_0", "grasp_1"}
    for name in figs.values():
        img = mpimg.imread(root / name)
        assert img.ndim == 3 and img.shape[0] > 100 and img[..., :3].std() > 0.02, name
    page = beyond_html(sec)
    assert "Beyond the paper" in page and page.count("<img") == 3 and page.count("<tr>") == 1 + 2
    e = sec["objects"]["(0.6, 0.5)"]
    assert f"<td>{e['curves']['learned+search'][-1]:.3f}</td>" in page and "sphere mesh (mesh)" in page
    assert "benchmarks/bench_plan.py" in page
    assert beyond_html(None) == "" and beyond_html({}) == ""


@pytest.mark.parametrize("kwargs, exc, match", [
    ({"checkpoints": (10, 5)}, ValueError, "checkpoints"), ({"checkpoints": (10, 50)}, ValueError, "checkpoints"),
    ({"checkpoints": ()}, ValueError, "checkpoints"), ({"budget": 0}, ValueError, "budget"),
    ({"seeds": 0}, ValueError, "seeds"), ({"optimum": 0}, ValueError, "optimum"),
    ({"meshes": "yes"}, TypeError, "meshes"),
])
def test_bad_sizes_are_refused(kwargs, exc, match) -> None:
    args = {"budget": 40, "checkpoints": (10, 40), "seeds": 1, "optimum": 10, "meshes": False, **kwargs}
    with pytest.raises(exc, match=match):
        BeyondConfig(**args)
    with pytest.raises(TypeError, match="config"):
        beyond_section(config={"budget": 40})
