"""`sqgrasp reproduce --quick` end to end, grasp pictures and scene export."""

from __future__ import annotations

import json

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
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
    assert (out / "index.html").read_text().count("<img") == 8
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
