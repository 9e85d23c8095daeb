"""The interactive report: its sections hold what they say (the gallery's picks, the planned grasps, Fig.
3's cells and hovers), it stays offline and small, and — in headless Chromium, when one is installed
(Debian: `apt-get install chromium`; scripts/setup.sh installs it) — it loads without a console error or
a failed request and every 3-D scene draws.

The quick report is built here (about 15 s on 2 cores). The full report is too slow to build in a test
(about 40 s of datasets and SVR fits beyond the quick one): the report browser test loads an existing one
named by $SQGRASP_FULL_REPORT (a report folder), or `report/` in the checkout when that is a full run, and
otherwise a small report page it builds itself in seconds (`small_report`: the report's own interactive
sections from small real datasets, a real SVR and real planned grasps); that the test fails on a broken
page is checked on two broken copies of it. A fit scene (`sqgrasp show fit.json`) is loaded too.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("plotly")

import browser  # noqa: E402 - tests/python/browser.py, beside this file

ROOT = Path(__file__).resolve().parents[2]
MAX_FULL_REPORT_BYTES = 20_000_000
NEEDS_CHROMIUM = ("no headless Chromium on this machine: install Debian's `chromium` (scripts/setup.sh does) or set "
                  "SQGRASP_CHROMIUM to a Chromium-family browser")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    from sqgrasp.reproduce import reproduce

    out = tmp_path_factory.mktemp("report")
    results = reproduce(out, quick=True, progress=False, log=lambda s: None, workers=0)
    return out, results


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    """A small but real report page, built in seconds: interactive_report's sections (every viewer and
    chart, REPORT_JS) from real datasets of a few grasps per position (two training shapes; Fig. 3 on the
    sphere), a real SVR's predictions and one shape's planned grasps, simulated; laid out as the report does."""
    import sqgrasp
    from sqgrasp.features import FEATURE_NAMES
    from sqgrasp.learn import GraspQualityModel
    from sqgrasp.planner import plan_and_test
    from sqgrasp.report_interactive import interactive_report
    from sqgrasp.reproduce import _fig3_grids
    from sqgrasp.sampling import fig3_protocol, paper_protocol

    root = tmp_path_factory.mktemp("small_report")
    shapes = [(1.0, 0.3), (0.6, 0.5)]
    sqgrasp.generate(paper_protocol(shapes, seed=0, n_per_position=2), root / "data" / "paper", workers=0,
                     progress=False)
    sqgrasp.generate(fig3_protocol([(1.0, 1.0)], seed=0, n_per_position=1), root / "data" / "fig3", workers=0,
                     progress=False)
    paper, fig3 = sqgrasp.load_dataset(root / "data" / "paper"), sqgrasp.load_dataset(root / "data" / "fig3")
    X = np.column_stack([paper.column(f"f{i}").to_numpy() for i in range(len(FEATURE_NAMES))])
    q = paper.column("quality").to_numpy()
    model = GraspQualityModel().fit(X, q)
    group = np.array([f"{a:g},{b:g}" for a, b in X[:, :2]])
    rows = np.arange(len(q))
    split = {"y": q, "pred": model.predict(X), "group": group, "groups": sorted(set(group)), "rows": rows}
    planned = {}
    for e1, e2 in shapes[:1]:
        entry = {"novel": False}
        for label, k in (("paper", 1), ("candidates", 2)):
            res = plan_and_test(model, e1, e2, candidates=k)
            g = res.grasp
            entry[label] = {"predicted": res.predicted_quality, "simulated": res.simulated_quality, "eta": g.eta,
                            "omega": g.omega, "roll": g.roll, "spread": g.spread, "n_candidates": len(res.candidates)}
        planned[f"{e1:.1f},{e2:.1f}"] = entry
    results = {"planned": planned, "figures": {}}
    parts, stats = interactive_report(root, results, paper=paper, fig3=fig3, fig3_grids=_fig3_grids(fig3),
                                      noise_q=q[:20], train=split, test=split)
    assert stats["mismatches"] == []
    order = ("fig3", "fig3_viewer", "fig4", "fig7", "fig5", "fig6", "planned", "gallery")
    (root / "index.html").write_text(f"""<!doctype html><html><head><meta charset="utf-8"><title>small report</title>
{parts['head']}</head><body>{''.join(parts[k] for k in order)}{parts['script']}</body></html>""", encoding="utf-8")
    return root


def _json_block(text: str, eid: str) -> dict:
    return json.loads(re.search(rf'id="{eid}-data">(.*?)</script>', text, re.S).group(1))


def _merged(viewer: dict, k: int) -> list[dict]:
    """What the page's script draws for variant k (the deltas merged onto their base)."""
    v = viewer["variants"][k]
    base = viewer["bases"][v["b"]]["data"]
    return [{**base[t["_b"]], **{a: b for a, b in t.items() if a != "_b"}} if "_b" in t else t for t in v["data"]]


def test_report_sections_offline_and_static_pictures_kept(quick) -> None:
    out, results = quick
    text = (out / "index.html").read_text()
    assert '<script src="assets/plotly.min.js"></script>' in text
    assert not re.search(r'<script[^>]+src="(?!assets/plotly\.min\.js)', text)  # no other script, no CDN
    assert not re.search(r'(src|href)="(https?:)?//', text)  # nothing fetched from the network
    from plotly.offline import get_plotlyjs

    assert (out / "assets" / "plotly.min.js").read_text() == get_plotlyjs()
    assert get_plotlyjs()[:200] not in text  # plotly.js once, in the assets folder only
    for cid in ("c-fig3-0", "c-fig3-1", "c-fig4", "c-fig5", "c-fig6", "c-fig7", "v-fig3", "v-planned", "v-gallery"):
        assert f'id="{cid}-data"' in text, cid
    assert text.count("<img") == 8 + len(results["beyond"]["figures"]) + len(results["dynamics"]["figures"])
    assert all((out / f).stat().st_size > 1000 for f in results["figures"].values())
    assert results["interactive"]["mismatches"] == []  # every grasp simulated again matched its dataset row


def test_gallery_shows_best_median_and_zero_of_each_shape(quick) -> None:
    import sqgrasp

    out, _ = quick
    g = _json_block((out / "index.html").read_text(), "v-gallery")
    t = sqgrasp.load_dataset(out / "data" / "paper")
    e1, e2, q = (t.column(c).to_numpy() for c in ("e1", "e2", "quality"))
    shapes = sorted(set(zip(e1.tolist(), e2.tolist())))
    labels = [v["label"] for v in g["variants"]]
    assert len(g["bases"]) == len(shapes) == 9  # one object per shape, stored once
    for a, b in shapes:
        mine = [v for v in g["variants"] if v["label"].startswith(f"({a:.1f}, {b:.1f}) ")]
        qs = q[(e1 == a) & (e2 == b)]
        best = mine[0]["layout"]["title"]["text"]
        assert "best" in mine[0]["label"] and f"epsilon {qs.max():.3f}" in best
        median = np.sort(qs)[(len(qs) - 1) // 2]
        assert "median" in mine[1]["label"] and f"epsilon {median:.3f}" in mine[1]["layout"]["title"]["text"]
        if (qs <= 0).any():
            assert "zero quality" in mine[2]["label"] and "epsilon 0.000" in mine[2]["layout"]["title"]["text"]
    assert len(labels) == len(set(labels))


def test_viewer_deltas_rebuild_full_scenes(quick) -> None:
    """A variant merged onto its base is the scene of that grasp: the object is its shape's, the links
    moved, the hand's faces are the base's."""
    out, _ = quick
    g = _json_block((out / "index.html").read_text(), "v-gallery")
    first, second = _merged(g, 0), _merged(g, 1)
    assert first[0] == g["bases"][0]["data"][0] == second[0]  # same shape: the object is shared
    assert set(g["variants"][1]["data"][0]) == {"_b"}  # ... and not stored again
    assert second[1]["i"] == first[1]["i"] and second[1]["x"] != first[1]["x"]  # palm moved, same faces
    assert [t["type"] for t in first] == [t["type"] for t in second]
    other = _merged(g, 3)  # the next shape
    assert other[0]["x"] != first[0]["x"]


def test_planned_viewer_matches_the_results(quick) -> None:
    out, results = quick
    import sqgrasp

    p = _json_block((out / "index.html").read_text(), "v-planned")
    seen = [k for k, e in results["planned"].items() if not e["novel"]]
    assert len(p["variants"]) == 2 * len(results["planned"]) + len(seen)  # + the best sampled grasp of a seen shape
    titles = [v["layout"]["title"]["text"] for v in p["variants"]]
    t = sqgrasp.load_dataset(out / "data" / "paper")
    e1, e2, q = (t.column(c).to_numpy() for c in ("e1", "e2", "quality"))
    for key in seen:
        a, b = (float(s) for s in key.split(","))
        best = q[np.isclose(e1, a) & np.isclose(e2, b)].max()
        assert any("sampled training grasps" in x and f"epsilon {best:.3f}" in x for x in titles), key
    for key, entry in results["planned"].items():
        e1, e2 = (float(s) for s in key.split(","))
        for label in ("candidates", "paper"):
            sim = entry[label]["simulated"]
            assert any(t.startswith(f"({e1:g}, {e2:g})") and f"simulated {sim:.3f}" in t
                       and f"predicted {entry[label]['predicted']:.3f}" in t for t in titles), (key, label)


def test_fig3_cells_hover_and_click_targets(quick) -> None:
    import sqgrasp

    out, _ = quick
    text = (out / "index.html").read_text()
    v = _json_block(text, "v-fig3")
    t = sqgrasp.load_dataset(out / "data" / "fig3")
    n_cells = 0
    for n in (0, 1):
        c = _json_block(text, f"c-fig3-{n}")
        h = c["data"][0]
        z, cells = np.array(h["z"], dtype=float), c["cells"]
        assert z.shape == (len(h["y"]), len(h["x"])) == (len(cells), len(cells[0]))
        assert "eta %{y}°" in h["hovertemplate"] and "customdata" in h["hovertemplate"]
        for i in range(z.shape[0]):
            for j in range(z.shape[1]):
                k = cells[i][j]
                title = v["variants"][k]["layout"]["title"]["text"]
                eta, omega = (float(re.search(rf"{a} (-?[0-9.]+)", title).group(1)) for a in ("eta", "omega"))
                assert abs(eta - h["y"][i]) < 0.11 and abs((omega - h["x"][j] + 180) % 360 - 180) < 0.11  # 0.1° text
                best = h["customdata"][i][j][1]  # the hover's best quality is that of the grasp shown
                assert abs(float(re.search(r"epsilon ([0-9.]+)", title).group(1)) - best) <= 6e-4
                n_cells += 1
    assert n_cells == len(v["variants"]) == 2 * 16 * 9 and t.num_rows == n_cells  # quick: one grasp per cell


def test_fig5_fig6_hover_gives_grasp_parameters(quick) -> None:
    import sqgrasp

    out, _ = quick
    text = (out / "index.html").read_text()
    t = sqgrasp.load_dataset(out / "data" / "paper")
    eta, q = np.degrees(t.column("eta").to_numpy()), t.column("quality").to_numpy()
    for cid in ("c-fig5", "c-fig6"):
        sim = _json_block(text, cid)["data"][0]
        pts = [(y, cd) for y, cd in zip(sim["y"], sim["customdata"]) if y is not None]
        assert len(pts) > 9
        for y, cd in pts[:40]:  # each point's eta and quality are those of a dataset row
            assert np.any((np.abs(eta - cd[1]) < 0.051) & (np.abs(q - y) < 5.1e-5))


def _chromium_or_skip() -> str:
    exe = browser.find_chromium()
    if exe is None:
        pytest.skip(NEEDS_CHROMIUM)
    return exe


CHECK = ("Array.from(document.querySelectorAll('.sq-3d')).map(function (d) { var s = d._fullLayout && "
         "d._fullLayout.scene && d._fullLayout.scene._scene; return [d.id, !!s, (d._fullData || []).length, "
         "d.querySelectorAll('canvas').length]; })")
REGIONS = "Array.from(document.querySelectorAll('.sq-3d')).map(function (d) { return d.id; })"


def _assert_page_ok(rep: browser.PageReport, n_scenes: int) -> None:
    assert rep.errors == [], "\n".join(rep.errors)
    local = ("file://", "data:")  # plotly draws heatmaps through data: images
    assert all(u.startswith(local) for u in rep.requests), [u for u in rep.requests if not u.startswith(local)]
    assert len(rep.check) == n_scenes
    for eid, has_scene, n_traces, canvases in rep.check:
        assert has_scene and n_traces >= 10 and canvases >= 1, eid
    assert set(rep.regions) == {c[0] for c in rep.check}
    for eid, png in rep.regions.items():  # the WebGL canvas drew the object and the hand: coloured pixels
        assert browser.coloured_fraction(png) > 0.02, f"{eid} looks blank"


def test_quick_report_in_headless_chromium(quick, tmp_path) -> None:
    exe = _chromium_or_skip()
    out, _ = quick
    # After the first drawing: a gallery choice and a click on a Fig. 3 cell redraw their viewers (no error).
    act = ("(async function () { var scenes = " + CHECK + "; var v = window.sqgraspViewers; "
           "await v['v-gallery'].show(4); var gd = document.getElementById('c-fig3-1');"
           "gd.emit('plotly_click', {points: [{pointNumber: [2, 3]}]});"
           "await new Promise(function (r) { setTimeout(r, 300); });"
           "return [scenes, document.getElementById('v-gallery').getAttribute('data-shown'), "
           "document.getElementById('v-fig3').getAttribute('data-shown'), "
           "document.querySelector('#v-fig3 .sq-caption').textContent]; })()")
    rep = browser.load_page((out / "index.html").as_uri(), chromium=exe, check=act, regions=REGIONS, height=1200)
    scenes, gallery, fig3, caption = rep.check
    rep.check = scenes
    _assert_page_ok(rep, 3)
    c = _json_block((out / "index.html").read_text(), "c-fig3-1")
    assert gallery == "4" and fig3 == str(c["cells"][2][3])
    assert "eta" in caption and "rounded diamond" in caption


def _full_report() -> Path | None:
    env = os.environ.get("SQGRASP_FULL_REPORT")
    for cand in ([Path(env)] if env else []) + [ROOT / "report"]:
        r = cand / "results.json"
        if r.is_file() and (cand / "assets" / "plotly.min.js").is_file():
            try:
                if json.loads(r.read_text()).get("quick") is False:
                    return cand
            except ValueError:
                continue
    return None


def test_report_in_headless_chromium(small_report) -> None:
    """The full report when there is one here, else the small report page built in seconds: no console
    error or failed request, all three 3-D viewers drawn, a gallery choice and a Fig. 3 click redraw."""
    exe = _chromium_or_skip()
    full = _full_report()
    if full is not None:
        size = sum(p.stat().st_size for p in full.iterdir() if p.is_file() and p.suffix in (".html", ".png", ".json"))
        size += (full / "assets" / "plotly.min.js").stat().st_size
        assert size < MAX_FULL_REPORT_BYTES, f"the full report is {size / 1e6:.1f} MB"
    page = (full or small_report) / "index.html"
    act = ("(async function () { var scenes = " + CHECK + "; var v = window.sqgraspViewers; "
           "await v['v-gallery'].show(v['v-gallery'].count - 1); var gd = document.getElementById('c-fig3-0');"
           "gd.emit('plotly_click', {points: [{pointNumber: [4, 5]}]});"
           "await new Promise(function (r) { setTimeout(r, 300); });"
           "return [scenes, document.getElementById('v-gallery').getAttribute('data-shown'), "
           "v['v-gallery'].count, document.getElementById('v-fig3').getAttribute('data-shown')]; })()")
    rep = browser.load_page(page.as_uri(), chromium=exe, check=act, regions=REGIONS, height=1200)
    scenes, gallery, count, fig3 = rep.check
    rep.check = scenes
    _assert_page_ok(rep, 3)
    assert gallery == str(count - 1) and fig3 == str(_json_block(page.read_text(), "c-fig3-0")["cells"][4][5])


def test_the_report_browser_check_fails_on_broken_pages(small_report, tmp_path) -> None:
    """Two broken copies of the small report: without plotly.js (nothing draws: a failed request, an
    exception, never ready) and with the gallery's grasps emptied (the page is fine, the scene blank)."""
    import shutil

    exe = _chromium_or_skip()
    text = (small_report / "index.html").read_text()
    missing = tmp_path / "missing"
    missing.mkdir()
    (missing / "index.html").write_text(text)  # no assets/plotly.min.js beside it
    rep = browser.load_page((missing / "index.html").as_uri(), chromium=exe, check=CHECK, timeout=5)
    assert any("failed request" in e for e in rep.errors) and any("Plotly is not defined" in e for e in rep.errors)
    with pytest.raises(AssertionError):
        _assert_page_ok(rep, 3)
    blank = tmp_path / "blank"
    shutil.copytree(small_report / "assets", blank / "assets")
    g = _json_block(text, "v-gallery")
    for b in g["bases"]:
        b["data"] = []
    for v in g["variants"]:
        v["data"] = []
    from sqgrasp.scene import json_for_script

    old = re.search(r'id="v-gallery-data">(.*?)</script>', text, re.S).group(1)
    (blank / "index.html").write_text(text.replace(old, json_for_script(g)))
    rep = browser.load_page((blank / "index.html").as_uri(), chromium=exe, check=CHECK, regions=REGIONS, height=1200)
    assert rep.errors == []  # a page that loads ...
    with pytest.raises(AssertionError, match="v-gallery-plot"):
        _assert_page_ok(rep, 3)  # ... but a scene that did not draw


def test_fit_scene_in_headless_chromium(tmp_path, capsys) -> None:
    """`sqgrasp show fit.json --html`: the fitted surface and the cloud's points (by part, outliers apart)
    draw offline, without an error."""
    import sqgrasp
    from sqgrasp.cli import main
    from sqgrasp.cloud_sampling import sample_superquadric

    exe = _chromium_or_skip()
    cloud = sample_superquadric(sqgrasp.Superquadric(0.6, 1.2, axes=(50.0, 30.0, 40.0)), 800, outliers=0.1, seed=0)
    path = sqgrasp.fit.save_fit(sqgrasp.fit.superquadric(cloud.points), tmp_path / "fit.json", cloud=cloud.points)
    page = tmp_path / "fit.html"
    assert main(["show", str(path), "--html", str(page)]) == 0
    info = json.loads(capsys.readouterr().out)
    check = ("Array.from(document.querySelectorAll('.sq-plot')).map(function (d) { return [d.id, "
             "(d._fullData || []).map(function (t) { return [t.name, t.type, (t.x || []).length]; })]; })")
    regions = "Array.from(document.querySelectorAll('.sq-plot')).map(function (d) { return d.id; })"
    rep = browser.load_page(page.as_uri(), chromium=exe, check=check, regions=regions)
    assert rep.errors == [], "\n".join(rep.errors)
    assert all(u.startswith("file://") for u in rep.requests)
    [(eid, traces)] = rep.check
    labels = sqgrasp.fit.load_fit(path).labels
    n_in, n_out = int(np.count_nonzero(labels == 0)), int(np.count_nonzero(labels < 0))
    assert info["points_kept"] == len(labels) == n_in + n_out and n_out > 0
    assert traces == [["part 0", "mesh3d", 1484],  # the 40 x 40 grid, poles and seam merged
                      [f"points of part 0 ({n_in})", "scatter3d", n_in],
                      [f"outliers ({n_out})", "scatter3d", n_out]]
    assert browser.coloured_fraction(rep.regions[eid]) > 0.02, "the fit scene looks blank"


def test_standalone_scene_pages_in_headless_chromium(tmp_path) -> None:
    """fig.write_html (plotly's own page, plotly.js inline) and write_page both draw offline; the drawn
    check can fail: the empty plot on the second page has no coloured pixels."""
    import sqgrasp
    from sqgrasp import Superquadric
    from sqgrasp.scene import scene_spec, write_page

    exe = _chromium_or_skip()
    sq = Superquadric(1.0, 1.0)
    tester = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq.mesh())
    r = tester.test(sq.surface_point(0.2, 0.3), sq.normal(0.2, 0.3), 0.5, 1.0)
    own = tmp_path / "own.html"
    sqgrasp.viz.scene(r).write_html(own)
    regions = "Array.from(document.querySelectorAll('.js-plotly-plot')).map(function (d) { return d.id; })"
    rep = browser.load_page(own.as_uri(), chromium=exe, ready=browser.PLOTLY_READY, regions=regions)
    assert rep.errors == [] and rep.requests == [own.as_uri()]
    assert [browser.coloured_fraction(p) > 0.02 for p in rep.regions.values()] == [True]
    empty = {"data": [], "layout": {"height": 300, "scene": {}}}
    page = write_page(tmp_path / "p.html", {"grasp": scene_spec(r), "object": scene_spec(sq), "empty": empty})
    rep = browser.load_page(page.as_uri(), chromium=exe, regions=regions)
    assert rep.errors == [] and len(rep.regions) == 3
    drawn = [browser.coloured_fraction(rep.regions[f"fig{k}"]) for k in range(3)]
    assert drawn[0] > 0.02 and drawn[1] > 0.02 and drawn[2] < 0.005, drawn


def test_cli_show_report_and_model(quick, tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    out, results = quick
    page = tmp_path / "planned.html"
    assert main(["show", str(out), "--html", str(page)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "report" and len(info["planned"]) == 2 * len(results["planned"])
    for row in info["planned"]:  # simulated again at the recorded parameters: the recorded quality
        assert abs(row["simulated"] - row["recorded"]) < 1e-9, row
    assert page.read_text().count('class="sq-plot"') == len(info["planned"])
    page = tmp_path / "plan.html"
    assert main(["show", str(out / "model.joblib"), "--shape", "0.6", "0.5", "--candidates", "2", "--html",
                 str(page)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["kind"] == "plan" and info["candidates"][0]["chosen"]
    assert info["candidates"][0]["simulated"] == max(c["simulated"] for c in info["candidates"])
    assert main(["show", str(out / "model.joblib"), "--html", str(page)]) == 2  # a model needs --shape
    assert "--shape" in capsys.readouterr().err


def test_report_without_plotly_keeps_its_static_page(quick, tmp_path, monkeypatch) -> None:
    import sys

    from sqgrasp.reproduce import _interactive
    from sqgrasp.report import write_html

    out, results = quick
    monkeypatch.setitem(sys.modules, "plotly", None)  # as if not installed
    r = dict(results)
    logs: list[str] = []
    assert _interactive(tmp_path, r, {}, {}, np.zeros(1), {}, logs.append) is None
    assert r["interactive"] is None and "plotly is not installed" in logs[0]
    write_html(tmp_path, r, None)
    text = (tmp_path / "index.html").read_text()
    assert "<script" not in text, text[text.find("<script") - 200:text.find("<script") + 100]
    assert text.count("<img") == 8 + len(r["beyond"]["figures"]) + len(r["dynamics"]["figures"])
    assert 'class="sq-viewer"' not in text
