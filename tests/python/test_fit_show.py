"""Fits on the command line and in pictures: `sqgrasp fit FILE` (point clouds and meshes, units, the
summary, the fit file, errors), `sqgrasp show fit.json` (page and PNG), the fit picture (sqgrasp.viz.
fit_image: the surfaces and the points, z-buffered against each other) and the fit scene (sqgrasp.scene)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.cli import main
from sqgrasp.cloud_sampling import sample_superquadric
from sqgrasp.fit import load_fit, save_fit
from sqgrasp.viz import BACKGROUND_ID, fit_image


def _truth() -> Superquadric:
    pose = np.eye(4)
    c, s = np.cos(0.5), np.sin(0.5)
    pose[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    pose[:3, 3] = (250.0, -30.0, 40.0)
    return Superquadric(0.7, 1.4, axes=(60.0, 35.0, 45.0), pose=pose)


@pytest.fixture(scope="module")
def sampled():
    """A noisy cloud with outliers, its fit and the record save_fit writes for it."""
    cloud = sample_superquadric(_truth(), 1500, noise=0.004, outliers=0.1, seed=4)
    fit = sqgrasp.fit.superquadric(cloud.points)
    return cloud, fit


@pytest.fixture
def record(sampled, tmp_path):
    cloud, fit = sampled
    return load_fit(save_fit(fit, tmp_path / "f.json", cloud=cloud.points))


# ----------------------------------------------------------------------------------------------------
# The picture


def test_the_picture_shows_the_surface_and_the_points_in_front(sampled, record) -> None:
    cloud, _ = sampled
    im = fit_image(record, width=320, height=240)
    n_parts = len(record.parts)
    ids, counts = np.unique(im.body, return_counts=True)
    area = dict(zip(ids.tolist(), counts.tolist()))
    assert area.get(0, 0) > 0.1 * im.body.size  # the fitted surface
    seen = ids[ids >= n_parts] - n_parts  # point i is body n_parts + i
    assert len(seen) > 0.25 * len(record.cloud)
    assert all(im.body_names[n_parts + i].startswith(f"point {i} (") for i in seen[:20])
    # each point seen is drawn where it projects, and it is one the camera can see: its true outward normal
    # faces the camera (the far side is hidden behind the surface) or it is an outlier outside it
    rows, cols = np.nonzero(im.body >= n_parts)
    at = im.project(record.cloud[im.body[rows, cols] - n_parts])
    radius_px = 0.0045 * np.linalg.norm(np.ptp(np.vstack([record.cloud, record.parts[0].mesh(40).vertices]), axis=0))
    assert np.max(np.hypot(at[:, 0] - cols - 0.5, at[:, 1] - rows - 0.5)) <= radius_px * im.scale + 1.5
    assert np.abs(record.cloud - cloud.points).max() < 1e-4  # all kept (fewer than the bound), in order
    shown = np.zeros(len(cloud.points), dtype=bool)
    shown[seen] = True
    facing = cloud.normals @ im.view  # the true outward normal against the direction to the camera
    surface = ~cloud.outlier
    assert shown[surface & (facing > 0.3)].mean() > 0.85  # the near side's points are seen ...
    assert shown[surface & (facing < -0.3)].mean() < 0.03  # ... the far side's hidden by the surface
    # outliers are grey, the part's points a darker shade of its colour (at each point's centre, when seen)
    big = fit_image(record, width=320, height=240, point_radius=4.0)
    checked = 0
    for i, (c, r) in zip(range(len(record.cloud)), big.project(record.cloud).astype(int)):
        if np.all(big.body[r - 1:r + 2, c - 1:c + 2] == n_parts + i):  # its colour alone about its centre
            rgb = big.rgb[r, c].astype(int)
            assert (np.ptp(rgb) < 8) == (record.labels[i] < 0), (i, rgb, record.labels[i])
            checked += 1
    assert checked > 100


def test_a_fit_without_its_cloud_draws_the_surface_alone(sampled) -> None:
    _, fit = sampled
    im = fit_image(fit, width=160, height=120)
    assert set(np.unique(im.body).tolist()) == {BACKGROUND_ID, 0} and im.body_names == ("part 0",)
    with pytest.raises(ValueError, match="point_radius"):
        fit_image(fit, point_radius=0.0)


@dataclass(frozen=True)
class TwoParts:
    parts: tuple
    labels: np.ndarray


def test_the_picture_of_two_parts_shows_both(tmp_path) -> None:
    a = Superquadric(1.0, 1.0, axes=(40.0, 40.0, 40.0))
    pose = np.eye(4)
    pose[:3, 3] = (0.0, 0.0, 90.0)
    b = Superquadric(0.2, 0.2, axes=(50.0, 30.0, 30.0), pose=pose)
    pa, pb = sample_superquadric(a, 400, seed=1).points, sample_superquadric(b, 400, seed=2).points
    fa, fb = sqgrasp.fit.superquadric(pa), sqgrasp.fit.superquadric(pb)
    labels = np.concatenate([np.zeros(400, int), np.ones(400, int)])
    rec = load_fit(save_fit(TwoParts((fa, fb), labels), tmp_path / "two.json", cloud=np.vstack([pa, pb])))
    im = fit_image(rec, width=200, height=200)
    ids = set(np.unique(im.body).tolist())
    assert {0, 1} <= ids and any(i >= 2 + 400 for i in ids) and any(2 <= i < 2 + 400 for i in ids)
    assert sqgrasp.viz.render_fit(rec, tmp_path / "two.png", title="two").stat().st_size > 5000


# ----------------------------------------------------------------------------------------------------
# The scene


def test_the_scene_holds_the_parts_and_the_labelled_points(record) -> None:
    from sqgrasp.scene import scene_spec

    spec = scene_spec(record)
    names = [t["name"] for t in spec["data"]]
    n_in = int(np.count_nonzero(record.labels == 0))
    assert names == ["part 0", f"points of part 0 ({n_in})", f"outliers ({len(record.labels) - n_in})"]
    part, pts, out = spec["data"]
    mesh = record.parts[0].mesh(40)
    assert np.abs(np.column_stack([part["x"], part["y"], part["z"]]) - mesh.vertices).max() < 0.006
    assert np.array_equal(np.column_stack([part["i"], part["j"], part["k"]]), mesh.faces)
    assert f"e1 {record.parts[0].e1:.3f}" in part["hovertemplate"]
    got = np.column_stack([pts["x"], pts["y"], pts["z"]])
    assert np.abs(got - record.cloud[record.labels == 0]).max() < 0.006
    assert len(out["x"]) == int(np.count_nonzero(record.labels < 0)) > 0
    assert f"{record.outliers} outliers" in spec["layout"]["title"]["text"]
    assert [t["name"] for t in scene_spec(record.parts[0])["data"]] == ["object"]  # a part is an object


def test_fits_display_themselves_in_notebooks(sampled, record) -> None:
    import plotly.io as pio

    _, fit = sampled
    old = pio.renderers.default
    try:
        pio.renderers.default = "plotly_mimetype"
        shown = [(record, 3), (fit, 1)]
        if hasattr(sqgrasp.fit, "superquadrics"):  # several superquadrics: their surfaces (the result keeps no cloud)
            many = sqgrasp.fit.superquadrics(sampled[0].points, max_parts=2)
            shown.append((many, len(many.parts)))
        for x, n in shown:
            bundle = x._repr_mimebundle_()
            assert len(bundle["application/vnd.plotly.v1+json"]["data"]) == n and bundle["text/plain"] == repr(x)
    finally:
        pio.renderers.default = old


# ----------------------------------------------------------------------------------------------------
# sqgrasp fit and sqgrasp show fit.json


def _run(capsys, *argv: str) -> tuple[int, dict | None, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, (json.loads(out) if code == 0 else None), err


def test_fit_a_cloud_in_metres(tmp_path, capsys) -> None:
    truth = _truth()
    cloud = sample_superquadric(truth, 1200, seed=0)
    np.savetxt(tmp_path / "scan.xyz", np.hstack([cloud.points / 1000.0, cloud.normals]))
    out, png = tmp_path / "out" / "fit.json", tmp_path / "fit.png"
    code, info, err = _run(capsys, "fit", str(tmp_path / "scan.xyz"), "--units", "m", "--out", str(out),
                           "--png", str(png))
    assert code == 0, err
    assert (info["fitted_kind"], info["fitted_units"], info["points"]) == ("points", "m", 1200)
    part = info["parts"][0]
    assert part["e1"] == pytest.approx(truth.e1, abs=1e-3) and part["e2"] == pytest.approx(truth.e2, abs=1e-3)
    assert sorted(part["semi_axes_mm"]) == pytest.approx(sorted(truth.semi_axes), abs=0.05)  # mm, not m
    assert part["center_mm"] == pytest.approx(truth.pose[:3, 3].tolist(), abs=0.05)
    rec = load_fit(out)
    assert rec.source == str(tmp_path / "scan.xyz") and rec.points == 1200 and len(rec.cloud) == 1200
    assert info["out"] == str(out) and info["png"] == str(png) and png.stat().st_size > 5000


def test_fit_a_mesh_and_ply_files_of_either_kind(tmp_path, capsys) -> None:
    import trimesh

    truth = Superquadric(1.0, 0.5, axes=(0.05, 0.03, 0.04))  # metres: a mesh file in m
    mesh = truth.mesh(48)
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(tmp_path / "box.stl")
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(tmp_path / "box.ply")
    trimesh.PointCloud(mesh.vertices).export(tmp_path / "cloud.ply")
    for name, kind, points in (("box.stl", "mesh", 800), ("box.ply", "mesh", 800),
                               ("cloud.ply", "points", len(mesh.vertices))):
        code, info, err = _run(capsys, "fit", str(tmp_path / name), "--units", "m", "--points", "800",
                               "--out", str(tmp_path / f"{name}.json"))
        assert code == 0, err
        assert (info["fitted_kind"], info["points"]) == (kind, points), name
        axes = sorted(info["parts"][0]["semi_axes_mm"])
        assert axes == pytest.approx([30.0, 40.0, 50.0], rel=0.03), name  # sampled on the mesh: near the truth


def test_fit_errors_are_one_line_and_exit_2(tmp_path, capsys) -> None:
    np.savetxt(tmp_path / "few.xyz", np.random.default_rng(0).normal(size=(5, 3)))
    (tmp_path / "junk.xyz").write_text("a b c\n1 2\n")
    good = tmp_path / "good.xyz"
    np.savetxt(good, sample_superquadric(_truth(), 100, seed=0).points)
    cases = [
        (["fit", str(tmp_path / "missing.xyz")], "does not exist"),
        (["fit", str(tmp_path)], "is not a file"),
        (["fit", str(tmp_path / "few.xyz"), "--out", str(tmp_path / "f.json")], "at least 10 points"),
        (["fit", str(tmp_path / "junk.xyz"), "--out", str(tmp_path / "f.json")], "could not be read"),
        (["fit", str(good), "--max-parts", "0"], "--max-parts 0 is out of range"),
        (["fit", str(good), "--outlier-ratio", "1"], "--outlier-ratio 1 is out of range"),
        (["fit", str(good), "--points", "3"], "--points 3 is out of range"),
        (["fit", str(good), "--out", str(tmp_path)], "is a folder"),
    ]
    for argv, message in cases:
        code, _, err = _run(capsys, *argv)
        errors = [line for line in err.splitlines() if line.startswith("sqgrasp fit: error: ")]
        assert code == 2 and len(errors) == 1 and message in errors[0] and err.endswith(errors[0] + "\n"), (argv, err)
    assert not (tmp_path / "f.json").exists()


def test_fit_several_parts(tmp_path, capsys) -> None:
    a = Superquadric(1.0, 1.0, axes=(40.0, 40.0, 40.0))
    pose = np.eye(4)
    pose[:3, 3] = (0.0, 0.0, 100.0)
    b = Superquadric(0.3, 0.3, axes=(60.0, 30.0, 30.0), pose=pose)
    pts = np.vstack([sample_superquadric(a, 600, seed=1).points, sample_superquadric(b, 600, seed=2).points])
    np.save(tmp_path / "two.npy", pts)
    code, info, err = _run(capsys, "fit", str(tmp_path / "two.npy"), "--max-parts", "2", "--out",
                           str(tmp_path / "two.json"))
    if not hasattr(sqgrasp.fit, "superquadrics"):
        assert code == 2 and "needs sqgrasp.fit.superquadrics" in err
        return
    assert code == 0, err
    rec = load_fit(tmp_path / "two.json")
    assert 1 <= len(rec.parts) <= 2 and len(info["parts"]) == len(rec.parts)
    assert sum(rec.inliers) + rec.outliers == rec.points == 1200


def test_show_a_fit_file_as_page_and_picture(sampled, tmp_path, capsys) -> None:
    cloud, fit = sampled
    path = save_fit(fit, tmp_path / "fit.json", cloud=cloud.points, source="scan.pcd", source_units="m",
                    source_kind="points")
    page, pic = tmp_path / "fit.html", tmp_path / "fit.png"
    code, info, err = _run(capsys, "show", str(path), "--html", str(page), "--out", str(pic), "--width", "200",
                           "--height", "150")
    assert code == 0, err
    assert info["kind"] == "fit" and info["fitted"] == "scan.pcd" and info["points_kept"] == len(cloud.points)
    assert info["parts"][0]["e1"] == fit.shape.e1 and info["html"] == str(page) and info["picture"] == str(pic)
    text = page.read_text()
    assert text.count('class="sq-plot"') == 1 and "points of part 0" in text and "fit of scan.pcd" in text
    import matplotlib.image as mpimg

    assert mpimg.imread(pic).shape[:2] == (150 + 24, 200)  # the picture, with its title above
    data = json.loads(path.read_text())
    data["version"] = 9
    (tmp_path / "new.json").write_text(json.dumps(data))
    code, _, err = _run(capsys, "show", str(tmp_path / "new.json"), "--html", str(page))
    assert code == 2 and "fit file" in err and "version 9" in err
    (tmp_path / "cut.json").write_text(path.read_text()[:500])  # a fit file cut short
    code, _, err = _run(capsys, "show", str(tmp_path / "cut.json"), "--html", str(page))
    assert code == 2 and "cut.json' is not JSON" in err and "a fit file" in err


def test_show_names_its_default_page_after_the_file(sampled, tmp_path, capsys, monkeypatch) -> None:
    _, fit = sampled
    save_fit(fit, tmp_path / "scan_fit.json")
    monkeypatch.chdir(tmp_path)
    code, info, err = _run(capsys, "show", "scan_fit.json")
    assert code == 0, err
    assert info["html"] == "scan_fit_fit.html" and Path("scan_fit_fit.html").stat().st_size > 100_000
