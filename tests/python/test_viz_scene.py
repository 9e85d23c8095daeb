"""Interactive scenes (sqgrasp.scene / sqgrasp.viz.scene): what each trace holds against the grasp it
shows, pages that open offline, the notebook display, and `sqgrasp show` writing pages."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.scene import PLOTLY_ASSET, scene_spec, write_page
from sqgrasp.viz import grasp_view

plotly = pytest.importorskip("plotly")

TOL = 0.006  # coordinates are rounded to 0.01 mm


@pytest.fixture(scope="module")
def grasp():
    sq = Superquadric(1.0, 0.3)
    tester = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq.mesh())
    r = tester.test(sq.surface_point(0.3, 0.5), sq.normal(0.3, 0.5), 1.0, np.radians(60))
    assert r.status == "ok" and r.num_contacts >= 3
    return tester, r


def _by_name(spec):
    return {t.get("name"): t for t in spec["data"]}


def _xyz(t):
    return np.column_stack([t["x"], t["y"], t["z"]]).astype(float)


def test_scene_holds_the_grasp(grasp) -> None:
    tester, r = grasp
    fig = sqgrasp.viz.scene(r)
    assert isinstance(fig, plotly.graph_objects.Figure)
    spec = scene_spec(r)
    t = spec["data"]
    hand = tester.hand
    # object, one mesh per link, contacts, cones, approach line and head: always this order and number
    assert [x["type"] for x in t] == ["mesh3d"] * (1 + hand.num_links) + ["scatter3d", "mesh3d", "scatter3d", "cone"]
    assert len(fig.data) == len(t)
    obj = t[0]
    assert np.abs(_xyz(obj) - tester.mesh.vertices).max() < TOL
    assert np.array_equal(np.column_stack([obj["i"], obj["j"], obj["k"]]), tester.mesh.faces)
    for link, m in zip(t[1:1 + hand.num_links], grasp_view(r).link_meshes()):
        assert np.abs(_xyz(link) - m.vertices).max() < TOL
        assert link["legendgroup"] == "hand"
    contacts = t[1 + hand.num_links]
    assert np.abs(_xyz(contacts) - r.contact_positions).max() < TOL
    names = hand.link_names
    for k, text in enumerate(contacts["text"]):
        assert names[r.contact_links[k]] in text and f"mu {r.contact_mu[k]:.2f}" in text
    assert spec["layout"]["scene"]["aspectmode"] == "data"
    assert f"{r.quality:.3f}" in spec["layout"]["title"]["text"]


def test_friction_cones_open_out_of_the_object_with_slope_mu(grasp) -> None:
    _, r = grasp
    h = 10.0
    spec = scene_spec(r, cone_height=h)
    cone = _by_name(spec)["friction cones"]
    v = _xyz(cone)
    assert len(v) == 9 * r.num_contacts  # an apex and 8 rim points per contact (the quality's 8-edge pyramid)
    assert len(cone["i"]) == 8 * r.num_contacts
    for k in range(r.num_contacts):
        apex, rim = v[9 * k], v[9 * k + 1:9 * k + 9]
        n = r.contact_normals[k] / np.linalg.norm(r.contact_normals[k])  # into the object
        assert np.abs(apex - r.contact_positions[k]).max() < TOL
        d = rim - apex
        axial = d @ -n  # out of the object, toward the hand
        lateral = np.linalg.norm(d - np.outer(d @ n, n), axis=1)
        assert np.allclose(axial, h, atol=0.02)
        assert np.allclose(lateral, h * r.contact_mu[k], atol=0.02)
    assert cone["i"] and max(max(cone["i"]), max(cone["j"]), max(cone["k"])) == len(v) - 1


def test_approach_points_along_the_palm_axis(grasp) -> None:
    _, r = grasp
    t = _by_name(scene_spec(r))
    line = _xyz(t["approach"])
    a = line[1] - line[0]
    z = np.asarray(r.palm_pose)[:3, 2]
    assert np.allclose(a / np.linalg.norm(a), z, atol=1e-3)
    head = t["approach head"]
    assert np.allclose([head["u"][0], head["v"][0], head["w"][0]], z, atol=1e-3)
    assert not scene_spec(r, approach=False)["data"][-1]["visible"]


def _two_rows(tester):
    """A batch of the `grasp` fixture's grasp at roll 0.2 and at its own roll 1.0 (row 1 is that grasp)."""
    sq = Superquadric(1.0, 0.3)
    p, n = sq.surface_point(0.3, 0.5), sq.normal(0.3, 0.5)
    batch = tester.test_many(np.array([p, p]), np.array([n, n]), np.array([0.2, 1.0]), np.full(2, np.radians(60)),
                             contacts=True)
    return batch, p, n


def test_batch_row_gives_the_same_scene_as_the_single_grasp(grasp) -> None:
    tester, r = grasp
    batch, p, n = _two_rows(tester)
    assert scene_spec(batch, index=1)["data"] == scene_spec(r)["data"]
    bare = tester.test_many(np.array([p]), np.array([n]), np.array([1.0]), np.array([np.radians(60)]))
    t = _by_name(scene_spec(bare, index=0))
    assert t["contacts (0)"]["x"] == [] and t["friction cones"]["x"] == []  # contacts unknown: none drawn
    with pytest.raises(TypeError, match="index"):
        scene_spec(batch)


def test_hand_object_and_layers() -> None:
    hand = sqgrasp.barrett_hand()
    spec = scene_spec(hand)
    assert len(spec["data"]) == hand.num_links and spec["data"][0]["name"] == "hand"
    closed = scene_spec(hand, dofs=[0.0, 1.0, 1.0, 1.0])
    assert np.abs(_xyz(closed["data"][3]) - _xyz(spec["data"][3])).max() > 10  # a distal link moved
    sq = Superquadric(0.6, 0.5)
    pts = sq.surface_point(np.linspace(-1, 1, 20), np.linspace(-3, 3, 20))
    path = np.tile(np.eye(4), (5, 1, 1))
    path[:, 2, 3] = np.linspace(0, -40, 5)
    s = scene_spec(sq, points=pts, parts=[sq.mesh(9)], path=path)
    names = [t["name"] for t in s["data"]]
    assert names == ["object", "part 0", "points (20)", "object path"]
    assert np.allclose(_xyz(s["data"][3])[:, 2], np.linspace(0, -40, 5))
    with pytest.raises(TypeError, match="GraspResult"):
        scene_spec("not a grasp")


def test_planned_grasp_is_simulated_again() -> None:
    from sqgrasp.learn import GraspQualityModel
    from sqgrasp.planner import plan_and_test

    rng = np.random.default_rng(0)
    X = np.column_stack([np.full(60, 1.0), np.full(60, 0.3), rng.normal(size=(60, 7))])
    model = GraspQualityModel().fit(X, np.exp(-np.sum(X[:, 2:5] ** 2, axis=1)))
    res = plan_and_test(model, 1.0, 0.3, candidates=2)
    spec = scene_spec(res)
    title = spec["layout"]["title"]["text"]
    assert f"simulated {res.simulated_quality:.3f}" in title and f"predicted {res.predicted_quality:.3f}" in title
    assert "best of 2 planned" in title
    assert scene_spec(res.candidates[0])["data"][0]["x"] == spec["data"][0]["x"]  # same object


def test_write_html_is_offline(grasp, tmp_path) -> None:
    _, r = grasp
    out = tmp_path / "g.html"
    sqgrasp.viz.scene(r).write_html(out)
    text = out.read_text()
    assert not re.search(r"<script[^>]+src=", text)  # nothing fetched: plotly.js is inline
    assert "cdn.plot.ly" not in text.split("/**")[0]


def test_page_embeds_plotly_once(grasp, tmp_path) -> None:
    _, r = grasp
    from plotly.offline import get_plotlyjs

    js = get_plotlyjs()
    page = write_page(tmp_path / "p.html", {"a": scene_spec(r), "b": sqgrasp.viz.scene(sqgrasp.barrett_hand())})
    text = page.read_text()
    assert text.count(js[:200]) == 1 and text.count('class="sq-plot"') == 2
    data = json.loads(re.search(r'id="fig0-data">(.*?)</script>', text).group(1))
    assert data["data"][0]["name"] == "object"
    page = write_page(tmp_path / "q" / "p.html", [scene_spec(r)], assets=True)
    text = page.read_text()
    assert js[:200] not in text and f'<script src="{PLOTLY_ASSET}"></script>' in text
    assert (page.parent / PLOTLY_ASSET).read_text() == js


def test_notebook_display(grasp) -> None:
    import plotly.io as pio

    _, r = grasp
    old = pio.renderers.default
    try:
        pio.renderers.default = "plotly_mimetype"
        bundle = r._repr_mimebundle_()
        assert "application/vnd.plotly.v1+json" in bundle and bundle["text/plain"] == repr(r)
        fig = bundle["application/vnd.plotly.v1+json"]
        assert len(fig["data"]) == 1 + sqgrasp.barrett_hand().num_links + 4
        assert "application/vnd.plotly.v1+json" in sqgrasp.barrett_hand()._repr_mimebundle_()
        orphan = type(r)(**{**{f: getattr(r, f) for f in r.__dataclass_fields__}, "tester": None})
        assert set(orphan._repr_mimebundle_()) == {"text/plain"}  # no tester: no scene, only the text
    finally:
        pio.renderers.default = old


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory):
    from sqgrasp.sampling import paper_protocol

    out = tmp_path_factory.mktemp("ds") / "paper"
    sqgrasp.generate(paper_protocol(seed=0, n_per_position=1), out, workers=0, progress=False)
    return out


def test_cli_show_dataset_row(small_dataset, tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    html = tmp_path / "row.html"
    assert main(["show", str(small_dataset), "--row", "5", "--html", str(html), "--out", str(tmp_path / "r.png")]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "dataset" and info["row"] == 5 and info["rows"] == 9 * 16
    assert info["same_as_stored"] is True  # simulated again: the stored quality and status
    assert info["html"] == str(html) and html.stat().st_size > 1_000_000 and (tmp_path / "r.png").exists()
    assert main(["show", str(small_dataset), "--html", str(html)]) == 0
    best = json.loads(capsys.readouterr().out)
    table = sqgrasp.load_dataset(small_dataset)
    assert best["row"] == int(np.argmax(table.column("quality").to_numpy()))


def test_cli_show_errors(small_dataset, tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    assert main(["show", "--html", str(tmp_path / "x.html")]) == 2
    assert "--shape" in capsys.readouterr().err
    assert main(["show", str(small_dataset), "--row", "100000", "--html", str(tmp_path / "x.html")]) == 2
    assert "outside the dataset" in capsys.readouterr().err
    (tmp_path / "junk.bin").write_bytes(b"\0" * 10)
    assert main(["show", str(tmp_path / "junk.bin"), "--html", str(tmp_path / "x.html")]) == 2
    assert "not a dataset folder" in capsys.readouterr().err


def test_cli_show_one_grasp_with_html(tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    html = tmp_path / "one.html"
    assert main(["show", "--shape", "1", "0.3", "--eta", "20", "--out", str(tmp_path / "g.png"), "--html",
                 str(html), "--width", "100", "--height", "80"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["html"] == str(html) and info["status"] in sqgrasp.STATUS_NAMES
    text = html.read_text()
    assert text.count('class="sq-plot"') == 1 and f"epsilon {info['quality']:.3f}" in text


def test_plans_register_with_ipython_by_name() -> None:
    """Plans get their scene in IPython without sqgrasp importing sqgrasp.planner (and scikit-learn) itself."""
    from sqgrasp.scene import repr_mimebundle
    from sqgrasp.viz import register_ipython

    class Formatter:
        def __init__(self):
            self.seen = []

        def for_type_by_name(self, module, name, fn):
            self.seen.append((module, name, fn))

    class Shell:
        class display_formatter:  # noqa: N801 - IPython's attribute names
            mimebundle_formatter = Formatter()

    assert register_ipython(Shell()) is True
    seen = Shell.display_formatter.mimebundle_formatter.seen
    assert {(m, n) for m, n, _ in seen} == {*(("sqgrasp.planner", n) for n in ("PlanTestResult", "CandidateResult",
                                                                            "PlannedGrasp")),
                                            ("sqgrasp.planning", "PlannedObjectGrasp")}
    assert all(fn is repr_mimebundle for _, _, fn in seen)
    assert register_ipython(object()) is False  # not a shell: nothing to do


def test_a_planned_object_grasp_has_its_scene() -> None:
    """sqgrasp.plan's answer draws the grasp it simulated: the same hand links and contacts as its result."""
    g = sqgrasp.plan(sqgrasp.Superquadric(1.0, 1.0), strategy="random", budget=8, seed=3)
    spec = scene_spec(g)
    direct = scene_spec(g.result)
    assert [t["name"] for t in spec["data"]] == [t["name"] for t in direct["data"]]
    title = spec["layout"]["title"]["text"]
    assert f"random, {g.simulations} simulations" in title and f"epsilon {g.simulated_quality:.3f}" in title
    with pytest.raises(TypeError, match="index"):
        scene_spec(g, index=0)


def test_a_batch_row_displays_itself(grasp) -> None:
    """batch.row(i) is that grasp's view: Jupyter shows its scene as it shows a GraspResult's."""
    import plotly.io as pio

    tester, r = grasp
    batch, _, _ = _two_rows(tester)
    row = batch.row(-1)
    assert row.index == 1 and row.quality == batch.quality[1] and "row 1: ok" in repr(row)
    old = pio.renderers.default
    try:
        pio.renderers.default = "plotly_mimetype"
        fig = row._repr_mimebundle_()["application/vnd.plotly.v1+json"]
    finally:
        pio.renderers.default = old
    assert fig["data"] == json.loads(json.dumps(scene_spec(r)["data"]))  # the grasp itself, simulated alone
    assert fig["layout"]["title"]["text"].startswith("row 1: ok, epsilon")
    with pytest.raises(ValueError, match="index = 2 is out of range"):
        batch.row(2)
