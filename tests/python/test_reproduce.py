"""`sqgrasp reproduce --quick` end to end: files, numbers, the setting and provenance the report records,
the test error over several splits, Fig. 5/6 shape labels, and the comparison with GraspIt!'s own results."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest
import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.report import table_rows
from sqgrasp.viz import render_grasp


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    from sqgrasp.reproduce import reproduce

    out = tmp_path_factory.mktemp("report")
    results = reproduce(out, quick=True, progress=False, log=lambda s: None)
    return out, results


def test_quick_report_files_and_numbers(quick_report) -> None:
    import matplotlib.image as mpimg

    out, results = quick_report
    assert (out / "index.html").read_text().count("<img") == 8 + len(results["beyond"]["figures"]) + len(
        results["dynamics"]["figures"])
    figs = results["figures"]
    assert set(figs) == {"fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "fig10"}
    for name in figs.values():
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100
        assert img[..., :3].std() > 0.02, f"{name} looks blank"
    r = json.loads((out / "results.json").read_text())
    assert r["dataset"]["grasps"] == 9 * 16 * 8
    assert 0 <= r["dataset"]["zero_quality"] <= r["dataset"]["grasps"]
    assert 0.0 <= r["noise"]["std"] < 0.5
    assert 0.0 <= r["training"]["test"]["error_std"] < 0.5
    for entry in r["planned"].values():
        for label in ("paper", "candidates"):
            assert 0.0 <= entry[label]["simulated"] <= 1.5
            assert entry[label]["plan_time_s"] > 0
        assert entry["candidates"]["simulated"] >= entry["paper"]["simulated"] - 1e-12


def test_report_records_the_setting_and_provenance(quick_report) -> None:
    out, _ = quick_report
    r = json.loads((out / "results.json").read_text())
    su = r["setup"]
    assert (su["svr"]["epsilon"], su["svr"]["gamma"], su["svr"]["C"]) == (0.02, 0.1, 600.0)
    assert su["svr"]["scale_features"] is False
    assert (su["selection"]["n_best_per_shape"], su["selection"]["n_test_per_shape"]) == (40, 5)  # quick sizes
    assert su["selection"]["n_test"] == 9 * 5 and su["selection"]["n_train"] == 9 * 35
    assert su["features"]["names"][:2] == ["e1", "e2"] and len(su["features"]["names"]) == 9
    links = su["materials"]["links"]
    assert su["materials"]["object"] == "metal"
    for name, v in links.items():
        assert (v["material"], v["mu"]) == (("rubber", 1.0) if name.endswith("distal") else ("plastic", 0.2)), name
    assert (su["mesh"]["vertices"], su["mesh"]["triangles"]) == (554, 1104)
    assert abs(su["mesh"]["extent_mm"] - 180.0) < 1e-9
    assert "primitives" in su["hand"]["differences_from_graspit"]
    pv = r["provenance"]
    assert pv["sqgrasp"] == sqgrasp.__version__ and pv["cores"] >= 1 and pv["cpu"]
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", pv["date_utc"])
    assert pv["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", pv["commit"])
    assert r["units"]["angles"] == "rad"
    page = (out / "index.html").read_text()
    for text in ("epsilon 0.02, gamma 0.1, C 600", "554 vertices", "rubber (mu 1.0)", pv["date_utc"], pv["cpu"],
                 "eta (deg)", "spread (deg)"):
        assert text in page, text
    if pv["commit"]:
        assert pv["commit"][:12] in page


def test_test_error_over_several_splits(quick_report) -> None:
    _, results = quick_report
    sp = results["training"]["splits"]
    assert sp["seeds"] == [0, 1, 2, 3, 4]
    v = np.array(sp["test_error_std"])
    assert v[0] == results["training"]["test"]["error_std"]  # the main split is seed 0, unchanged
    assert len(set(v.tolist())) == 5  # different held-out grasps, different errors
    assert sp["min"] <= sp["mean"] <= sp["max"] and sp["std"] > 0
    assert abs(sp["std"] - np.std(v, ddof=1)) < 1e-15
    rows = {a: b for a, b, _ in table_rows(results)}
    spread_row = next(b for a, b in rows.items() if "5 splits" in a)
    assert f"{sp['mean']:.4f} ± {sp['std']:.4f}" in spread_row


def test_single_ascent_and_extension_are_separate_rows(quick_report) -> None:
    _, results = quick_report
    rows = table_rows(results)
    for a, _ours, c in rows:
        assert not ("single ascent" in a and "maxima" in a)
        if "maxima" in a:
            assert "not in the paper" in c
        else:
            assert "§" in c, (a, c)  # every paper value names its section (and figure)
    for key, fig in (("1.0,0.3", "Fig. 8"), ("0.6,0.5", "Fig. 9"), ("1.3,0.2", "Fig. 10")):
        mine = [(a, b, c) for a, b, c in rows if a.startswith(f"planned grasp ({key})")]
        assert len(mine) == 2
        (a1, b1, c1), (a2, b2, _) = mine
        e = results["planned"][key]
        assert "single ascent" in a1 and fig in c1 and b1.startswith(f"{e['paper']['simulated']:.3f}")
        assert "maxima" in a2 and b2.startswith(f"{e['candidates']['simulated']:.3f}")


def test_fig5_fig6_groups_labelled_with_shapes() -> None:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from sqgrasp.report import _plot_by_shape

    data = {"y": np.array([0.1, 0.3, 0.2, 0.5, 0.4]), "pred": np.zeros(5),
            "group": np.array(["0.3,1", "0.3,1", "1.7,0.3", "1.7,0.3", "1.7,0.3"]), "groups": ["0.3,1", "1.7,0.3"]}
    fig, ax = plt.subplots()
    _plot_by_shape(ax, data)
    assert [t.get_text() for t in ax.get_xticklabels()] == ["(0.3, 1.0)", "(1.7, 0.3)"]
    np.testing.assert_allclose(ax.get_xticks(), [0.5, 3.0])  # the middle of each group
    plt.close(fig)


def test_graspit_comparison_in_the_report(quick_report) -> None:
    out, results = quick_report
    g = results["graspit"]["shapes"]
    assert list(g) == ["se_e1_1.0_e2_1.0", "se_e1_1.0_e2_0.3"]
    assert [v["grasps"] for v in g.values()] == [180, 180]
    # GraspIt!'s own counts come from the shipped oracle file; sqgrasp's must be close to them.
    assert [v["force_closure"]["graspit"] for v in g.values()] == [170, 151]
    for v in g.values():
        assert v["force_closure"]["agree"] > 0.85 and v["epsilon"]["pearson"] > 0.5
        assert abs(v["epsilon"]["sqgrasp_mean"] - v["epsilon"]["graspit_mean"]) < 0.1
    page = (out / "index.html").read_text()
    assert "Against GraspIt! itself" in page and "PROVENANCE.md" in page


def test_oracle_files_ship_with_their_provenance() -> None:
    from sqgrasp.graspit_oracle import oracle_dir

    d = oracle_dir()
    prov = (d / "PROVENANCE.md").read_text()
    files = sorted(p.name for p in d.iterdir() if p.name != "PROVENANCE.md")
    assert files == ["contacts.csv", "grasps.csv", "se_e1_1.0_e2_0.3.off", "se_e1_1.0_e2_1.0.off"]
    for name in files:
        digest = hashlib.sha256((d / name).read_bytes()).hexdigest()
        assert f"`{name}` | `{digest}`" in prov, name
    shared = Path(__file__).resolve().parents[3] / "shared" / "reference" / "graspit-oracle"
    if shared.is_dir():  # the project's own checkout: the copies are unchanged
        for name in files:
            assert (shared / name).read_bytes() == (d / name).read_bytes(), name


def test_compare_graspit_script_and_bad_input(tmp_path, capsys) -> None:
    import runpy

    from sqgrasp.graspit_oracle import compare_graspit

    script = Path(__file__).resolve().parents[2] / "scripts" / "compare_graspit.py"
    main = runpy.run_path(str(script))["main"]
    assert main(["--json", str(tmp_path / "c.json")]) == 0
    res = json.loads((tmp_path / "c.json").read_text())
    assert res["se_e1_1.0_e2_1.0"]["force_closure"]["graspit"] == 170
    assert "force closure: GraspIt! / sqgrasp / agreement" in capsys.readouterr().out
    with pytest.raises(ValueError, match="holds no grasps.csv"):
        compare_graspit(tmp_path)
    with pytest.raises(TypeError, match="oracle must be"):
        compare_graspit(3)


def test_rerun_reuses_the_data(quick_report) -> None:
    from sqgrasp.reproduce import reproduce

    out, first = quick_report
    logs: list[str] = []
    again = reproduce(out, quick=True, progress=False, log=logs.append)
    assert any("chunks reused" in s and "144 chunks reused" in s for s in logs), logs
    assert again["dataset"] == first["dataset"]


@pytest.fixture(scope="module")
def grasp():
    sq = Superquadric(1.0, 1.0)
    tester = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq.mesh())
    return tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.3, np.deg2rad(60))


def test_render_grasp_size_and_coverage(tmp_path, grasp) -> None:
    import matplotlib.image as mpimg

    path = render_grasp(grasp, tmp_path / "g.png", width=320, height=240)
    img = mpimg.imread(path)
    assert img.shape[:2] == (240, 320)
    non_white = np.any(img[..., :3] < 0.95, axis=-1)
    assert non_white.mean() > 0.1  # the object and hand cover a good part of the frame
    blue = (img[..., 2] > img[..., 0] + 0.1)  # the object's colour
    assert blue.mean() > 0.02


def test_cli_show(tmp_path, capsys) -> None:
    import json

    from sqgrasp.cli import main

    out = tmp_path / "g.png"
    assert main(["show", "--shape", "1.0", "0.3", "--eta", "20", "--omega", "30", "--roll", "40", "--spread", "60",
                 "--out", str(out), "--scene", str(tmp_path / "s.ply"), "--width", "200", "--height", "150"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["status"] == "ok" and 0.0 <= info["quality"] < 1.5
    assert out.stat().st_size > 1000 and (tmp_path / "s.ply").stat().st_size > 1000
    assert main(["show", "--shape", "3.0", "0.3", "--out", str(out)]) == 2  # e1 out of range: a clear error


def test_learners_section_in_the_report(quick_report) -> None:
    """The other learners on the report's own split (sqgrasp.report_learners), beside the paper's SVR."""
    out, results = quick_report
    sec = json.loads((out / "results.json").read_text())["learners"]
    assert list(sec["learners"]) == ["svr", "gbt", "mlp", "gp", "nearest_shape"]
    assert sec["learners"]["svr"]["test"] == results["training"]["test"]
    assert set(sec["learners"]["gp"]["planned"]) == set(results["planned"])
    assert "Other learners on the paper's split" in (out / "index.html").read_text()


def test_beyond_the_paper_section_in_the_report(quick_report) -> None:
    """Planning by simulation (sqgrasp.report_beyond): the three test shapes' curves, monotone in the
    simulations spent, learned+search never below its learned seeds, and their pictures."""
    import matplotlib.image as mpimg

    out, results = quick_report
    sec = json.loads((out / "results.json").read_text())["beyond"]
    assert list(sec["objects"]) == ["(1, 0.3)", "(0.6, 0.5)", "(1.3, 0.2)"] and sec["config"]["checkpoints"][-1] == 60
    for label, e in sec["objects"].items():
        for name, c in e["curves"].items():
            assert np.all(np.diff(c) >= 0.0) and 0.0 <= c[0] and c[-1] < 1.5, (label, name, c)
        assert e["curves"]["learned+search"][-1] >= e["learned"]["quality"]
        assert e["grasp"]["quality"] == e["final"]["learned+search"][0]
    assert set(sec["figures"]) == {"curves", "grasp_0", "grasp_1", "grasp_2"}
    for name in sec["figures"].values():
        assert mpimg.imread(out / name)[..., :3].std() > 0.02, name
    page = (out / "index.html").read_text()
    assert "Beyond the paper" in page and "real meshes left out (quick run)" in page


def test_does_the_grasp_hold_section_in_the_report(quick_report) -> None:
    """Dynamic validation of the paper's grasps (sqgrasp.report_dynamics) in the report: the bins and the
    outcomes add up, the typical cases are pictured (test_report_dynamics checks the counts themselves)."""
    import matplotlib.image as mpimg

    from sqgrasp.report_dynamics import DynamicsSectionConfig

    out, results = quick_report
    sec = json.loads((out / "results.json").read_text())["dynamics"]
    assert sec["config"] == {"grasps": DynamicsSectionConfig.quick().grasps, "seed": 0, "protocol": "six_axis"}
    assert sum(r["grasps"] for r in sec["by_epsilon"]) == sec["validated"]
    assert sum(r["held"] for r in sec["by_epsilon"]) == sec["held"] == sec["outcomes"]["held"]
    assert sec["force_closure"] + sec["zero_epsilon"] == sec["validated"]
    for key, name in sec["figures"].items():
        assert sec["cases"][key] is not None and mpimg.imread(out / name)[..., :3].std() > 0.02, name
    page = (out / "index.html").read_text()
    assert "Does the grasp hold?" in page and f"{sec['held']:,} of {sec['validated']:,}" in page
