"""Superquadric and Mesh Python API: vectorisation, file round-trips, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Mesh, Superquadric


def test_paper_mesh_shape_and_extent() -> None:
    mesh = Superquadric(1.0, 0.3).mesh()
    assert mesh.vertices.shape == (554, 3)
    assert mesh.faces.shape == (1104, 3) and mesh.faces.dtype == np.int32
    assert mesh.is_closed
    ext = mesh.vertices.max(axis=0) - mesh.vertices.min(axis=0)
    assert ext.max() == pytest.approx(180.0, abs=1e-9)


def test_vectorised_over_any_shape_and_broadcast() -> None:
    sq = Superquadric(0.6, 1.4, a=(1.0, 2.0, 0.5))
    eta = np.linspace(-1.5, 1.5, 12).reshape(3, 4)
    omega = np.linspace(-3.0, 3.0, 4)
    pts = sq.surface_point(eta, omega)
    assert pts.shape == (3, 4, 3)
    for i in range(3):
        for j in range(4):
            np.testing.assert_array_equal(pts[i, j], sq.surface_point(eta[i, j], omega[j]))
    assert sq.surface_point(0.1, 0.2).shape == (3,)
    np.testing.assert_allclose(sq.inside_outside(pts), 1.0, atol=1e-9)
    n = sq.normal(eta, omega)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    # semi-axes: largest extent 180 mm along y (a2 = 2)
    np.testing.assert_allclose(sq.semi_axes, [45.0, 90.0, 22.5])


def test_ray_point_inverts_directions() -> None:
    sq = Superquadric(0.3, 1.7)
    pts = sq.surface_point(np.array([0.3, -0.9, 1.2]), np.array([0.1, 2.0, -2.5]))
    back = sq.ray_point(pts / np.linalg.norm(pts, axis=-1, keepdims=True))
    np.testing.assert_allclose(back, pts, atol=1e-9)
    with pytest.raises(ValueError, match="u must be non-zero"):
        sq.ray_point([[0.0, 0.0, 0.0]])


def test_sphere_points_are_on_90mm_sphere() -> None:
    sq = Superquadric(1.0, 1.0)
    rng = np.random.default_rng(0)
    p = sq.surface_point(rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50))
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 90.0, atol=1e-9)


@pytest.mark.parametrize("ext", [".off", ".obj", ".stl", ".ply"])
def test_mesh_file_round_trip(tmp_path, ext: str) -> None:
    mesh = Superquadric(1.7, 0.3).mesh(12)
    path = mesh.save(tmp_path / f"shape{ext}")
    back = Mesh.load(path)
    assert back.is_closed
    assert len(back.vertices) == len(mesh.vertices)
    assert len(back.faces) == len(mesh.faces)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-5)  # STL stores float32


def test_training_set() -> None:
    shapes = sqgrasp.paper_training_set()
    assert len(shapes) == 9 and len(set(shapes)) == 9
    assert {e for s in shapes for e in s} == {0.3, 1.0, 1.7}


@pytest.mark.parametrize("kwargs,match", [
    (dict(e1=0.0, e2=1.0), "e1 = 0.0 is out of range"),
    (dict(e1=2.5, e2=1.0), "e1 = 2.5 is out of range"),
    (dict(e1=1.0, e2=float("nan")), "e2 = nan is out of range"),
    (dict(e1=1.0, e2=1.0, a=(1.0, 0.0, 1.0)), "a2 = 0.0 is out of range"),
    (dict(e1=1.0, e2=1.0, a=(1.0, 1.0)), "a must have shape"),
    (dict(e1=1.0, e2=1.0, extent=float("inf")), "extent must be finite|extent = inf"),
    (dict(e1=1.0, e2=1.0, extent=-1.0), "extent = -1.0 is out of range"),
])
def test_bad_parameters(kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Superquadric(**kwargs)


def test_bad_arguments() -> None:
    sq = Superquadric(1.0, 1.0)
    with pytest.raises(TypeError):
        Superquadric("1", 1.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="resolution = 3 is out of range"):
        sq.mesh(3)
    with pytest.raises(TypeError, match="resolution must be an integer"):
        sq.mesh(2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="eta must be finite"):
        sq.surface_point([0.1, np.nan], 0.0)
    with pytest.raises(ValueError, match="broadcast"):
        sq.surface_point(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="points must have shape"):
        sq.inside_outside(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="faces index vertices out of range"):
        Mesh(np.zeros((3, 3)), [[0, 1, 5]])
    with pytest.raises(ValueError, match="unsupported extension"):
        sq.mesh(5).save("x.xyz")


def test_cli_shapes(tmp_path, capsys) -> None:
    from sqgrasp.cli import main
    assert main(["shapes", "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("*.off"))) == 9
    assert "554" in capsys.readouterr().out


def test_latitude_outside_its_range_is_refused() -> None:
    sq = Superquadric(1.0, 0.3)
    with pytest.raises(ValueError, match="eta = 3.0 is outside"):
        sq.surface_point(3.0, 0.0)
    with pytest.raises(ValueError, match="eta = -1.6"):
        sq.normal(np.array([0.0, -1.6]), 0.0)
    # The ends are in range, and omega wraps around.
    np.testing.assert_allclose(sq.surface_point(np.pi / 2, 0.0), sq.surface_point(np.pi / 2, 5.0), atol=1e-9)
    np.testing.assert_allclose(sq.surface_point(0.3, 0.5 + 2 * np.pi), sq.surface_point(0.3, 0.5), atol=1e-9)
