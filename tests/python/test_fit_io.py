"""Fit files (sqgrasp.fit.save_fit / load_fit): a fit read back is the fitted superquadric bit for bit and
grasps the same; the cloud kept is a bounded subsample of the fitted points with their labels; multi-part
results (parts and labels) round-trip; every kind of bad file is refused naming the file and the problem."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.cloud_sampling import sample_superquadric
from sqgrasp.fit import load_fit, save_fit
from sqgrasp.fit_io import FORMAT, VERSION, FitRecord


def _posed(e1: float, e2: float, axes: tuple[float, float, float], at: tuple[float, float, float],
           turn: float) -> Superquadric:
    c, s = np.cos(turn), np.sin(turn)
    pose = np.eye(4)
    pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    pose[:3, 3] = at
    return Superquadric(e1, e2, axes=axes, pose=pose)


@pytest.fixture(scope="module")
def single():
    truth = _posed(0.6, 1.3, (60.0, 35.0, 45.0), (300.0, -40.0, 25.0), 0.4)
    cloud = sample_superquadric(truth, 1200, noise=0.005, outliers=0.15, seed=1)
    return cloud.points, sqgrasp.fit.superquadric(cloud.points, seed=0)


@dataclass(frozen=True)
class TwoParts:
    """A multi-part result as sqgrasp.fit.superquadrics returns one: .parts, .labels, .object."""

    parts: tuple
    labels: np.ndarray
    object: object = None


@pytest.fixture(scope="module")
def two_parts():
    a = _posed(1.0, 1.0, (40.0, 40.0, 60.0), (0.0, 0.0, 0.0), 0.0)
    b = _posed(0.3, 0.3, (50.0, 30.0, 20.0), (0.0, 0.0, 90.0), 0.7)
    pa, pb = sample_superquadric(a, 600, seed=2).points, sample_superquadric(b, 400, outliers=0.1, seed=3).points
    fa, fb = sqgrasp.fit.superquadric(pa), sqgrasp.fit.superquadric(pb)
    labels = np.concatenate([np.where(fa.inliers, 0, -1), np.where(fb.inliers, 1, -1)])
    return np.vstack([pa, pb]), TwoParts((fa, fb), labels)


def _rows(a: np.ndarray) -> list[tuple[float, ...]]:
    return [tuple(r) for r in np.round(a, 4).tolist()]


def test_single_fit_round_trips_bit_for_bit(single, tmp_path) -> None:
    points, fit = single
    path = save_fit(fit, tmp_path / "f.json", cloud=points, source="scan.ply", source_units="m",
                    source_kind="points")
    rec = load_fit(path)
    assert isinstance(rec, FitRecord) and rec.path == path and len(rec.parts) == 1
    part = rec.parts[0]
    assert part == fit.shape  # the same spec: e1, e2, semi-axes and pose, every bit
    assert np.array_equal(part.pose, fit.shape.pose) and np.array_equal(part.semi_axes, fit.shape.semi_axes)
    assert rec.residuals == (fit.residual,) and rec.inliers == (int(fit.inliers.sum()),)
    assert rec.points == len(points) and rec.outliers == int((~fit.inliers).sum()) > 0
    assert (rec.source, rec.source_units, rec.source_kind) == ("scan.ply", "m", "points")
    # every point kept (fewer than the bound), in order, with its label: 0 on the surface, -1 an outlier
    assert _rows(rec.cloud) == _rows(points)
    assert np.array_equal(rec.labels, np.where(fit.inliers, 0, -1))
    doc = json.loads(path.read_text())
    assert (doc["format"], doc["version"], doc["units"]) == (FORMAT, VERSION, "mm")
    assert set(doc["parts"][0]) == {"e1", "e2", "semi_axes", "pose", "residual", "inliers"}


def test_a_loaded_part_grasps_as_the_fitted_one(single, tmp_path) -> None:
    points, fit = single
    part = load_fit(save_fit(fit, tmp_path / "f.json")).parts[0]
    hand = sqgrasp.barrett_hand()
    results = []
    for shape in (fit.shape, part):
        tester = sqgrasp.GraspTester.for_object(hand, shape)
        results.append(tester.test(shape.surface_point(0.2, 0.4), shape.normal(0.2, 0.4), 0.3, 1.0))
    assert results[0].status == results[1].status and results[0].quality == results[1].quality
    assert np.array_equal(results[0].palm_pose, results[1].palm_pose)


def test_the_cloud_kept_is_a_bounded_labelled_subsample(single, tmp_path) -> None:
    points, fit = single
    label_of = dict(zip(_rows(points), np.where(fit.inliers, 0, -1).tolist()))
    order = {r: i for i, r in enumerate(_rows(points))}
    a = load_fit(save_fit(fit, tmp_path / "a.json", cloud=points, max_points=300, seed=5))
    assert len(a.cloud) == 300 and a.points == len(points)
    kept = _rows(a.cloud)
    assert all(r in label_of for r in kept)  # points of the fitted cloud, ...
    assert [order[r] for r in kept] == sorted(order[r] for r in kept)  # ... in input order, ...
    assert a.labels.tolist() == [label_of[r] for r in kept]  # ... each with its own label
    again = save_fit(fit, tmp_path / "b.json", cloud=points, max_points=300, seed=5)
    assert again.read_bytes() == (tmp_path / "a.json").read_bytes()  # deterministic for a seed
    other = load_fit(save_fit(fit, tmp_path / "c.json", cloud=sqgrasp.PointCloud(points), max_points=300, seed=6))
    assert _rows(other.cloud) != kept
    bare = load_fit(save_fit(fit, tmp_path / "d.json"))
    assert bare.cloud is None and bare.labels is None and bare.points == len(points)


def test_multi_part_result_round_trips(two_parts, tmp_path) -> None:
    points, result = two_parts
    rec = load_fit(save_fit(result, tmp_path / "two.json", cloud=points))
    assert rec.parts == tuple(p.shape for p in result.parts)
    assert rec.inliers == tuple(int(np.count_nonzero(result.labels == k)) for k in (0, 1))
    assert rec.residuals == tuple(p.residual for p in result.parts)
    assert np.array_equal(rec.labels, result.labels) and rec.outliers == int(np.count_nonzero(result.labels < 0))
    with pytest.raises(ValueError, match="labels must be part indices"):
        save_fit(TwoParts(result.parts, np.full(len(points), 2)), tmp_path / "x.json")


def test_the_record_is_an_object_the_tester_takes(two_parts, single, tmp_path) -> None:
    _, fit = single
    assert load_fit(save_fit(fit, tmp_path / "one.json")).object == fit.shape
    composite = pytest.importorskip("sqgrasp.composite")
    points, result = two_parts
    obj = load_fit(save_fit(result, tmp_path / "two.json", cloud=points)).object
    assert isinstance(obj, composite.CompositeObject) and obj.parts == tuple(p.shape for p in result.parts)


def test_bad_arguments_to_save_fit(single, tmp_path) -> None:
    points, fit = single
    with pytest.raises(ValueError, match="cloud holds 10 points but the fit labels"):
        save_fit(fit, tmp_path / "f.json", cloud=points[:10])
    with pytest.raises(TypeError, match="fit must be a SuperquadricFit"):
        save_fit(fit.shape, tmp_path / "f.json")
    with pytest.raises(ValueError, match="units = 'inch'"):
        save_fit(fit, tmp_path / "f.json", source_units="inch")
    with pytest.raises(ValueError, match="source_kind"):
        save_fit(fit, tmp_path / "f.json", source_kind="scan")
    with pytest.raises(ValueError, match="max_points"):
        save_fit(fit, tmp_path / "f.json", max_points=-1)
    assert not (tmp_path / "f.json").exists()


def _good(single, tmp_path: Path) -> dict:
    points, fit = single
    return json.loads(save_fit(fit, tmp_path / "good.json", cloud=points, max_points=50).read_text())


def _broken(doc: dict, edit) -> dict:
    d = json.loads(json.dumps(doc))
    edit(d)
    return d


BAD = [
    (lambda d: d.update(format="sqgrasp.report"), "not a sqgrasp fit file"),
    (lambda d: d.update(version=2), "version 2, written by a newer sqgrasp"),
    (lambda d: d.update(version="1"), "not a fit-file version"),
    (lambda d: d.update(units="m"), "units 'm'"),
    (lambda d: d.pop("parts"), "has no 'parts'"),
    (lambda d: d.update(parts=[]), "non-empty list"),
    (lambda d: d["parts"][0].pop("pose"), r"parts\[0\] has no 'pose'"),
    (lambda d: d["parts"][0].update(e1=3.0), r"parts\[0\]: e1 = 3.0 is out of range"),
    (lambda d: d["parts"][0].update(semi_axes=[1.0, 2.0]), r"parts\[0\].semi_axes must have shape \(3,\)"),
    (lambda d: d["parts"][0]["pose"][0].__setitem__(0, 2.0), "not rigid"),
    (lambda d: d["parts"][0].update(residual=-1.0), r"parts\[0\].residual = -1.0 is out of range"),
    (lambda d: d["parts"][0].update(inliers=10**6), r"parts\[0\].inliers = 1000000 is out of range"),
    (lambda d: d["cloud"]["labels"].__setitem__(0, 1), "labels must be part indices -1"),
    (lambda d: d["cloud"].update(labels=[0]), r"cloud.labels must have shape \(50,\)"),
    (lambda d: d["cloud"]["points"].__setitem__(0, [1.0, "x", 2.0]), "cloud.points must be numeric"),
    (lambda d: d["source"].update(units="furlong"), "units = 'furlong'"),
    (lambda d: d.update(points=3), r"parts\[0\].inliers = \d+ is out of range: allowed 0 <= parts\[0\].inliers <= 3"),
    (lambda d: (d.update(points=40), d["parts"][0].update(inliers=10)), "cloud holds 50 points, more than the 40"),
]


@pytest.mark.parametrize("edit, message", BAD)
def test_bad_files_are_refused_naming_the_file(single, tmp_path, edit, message) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_broken(_good(single, tmp_path), edit)))
    with pytest.raises(ValueError, match=message) as e:
        load_fit(bad)
    assert str(e.value).startswith(f"fit file {str(bad)!r}")


def test_files_that_are_not_fit_files(single, tmp_path) -> None:
    cases = {"not.json": "{'format': 1", "list.json": "[1, 2]", "nan.json": None, "bin.json": b"\xff\xfe\0"}
    text = json.dumps(_good(single, tmp_path)).replace('"residual":', '"residual": NaN, "x":', 1)
    cases["nan.json"] = text
    expect = {"not.json": "is not JSON", "list.json": "format 'list'", "nan.json": "holds NaN",
              "bin.json": "is not JSON"}
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode())
        with pytest.raises(ValueError, match=expect[name]):
            load_fit(p)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_fit(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="is not a file"):
        load_fit(tmp_path)
