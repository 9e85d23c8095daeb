"""Grasp quality (sqgrasp.quality): analytic cases, both methods against scipy's qhull on thousands of
grasp-like and adversarial sets and on every GraspIt! oracle grasp, invariances, degenerate sets and
bad input."""

from __future__ import annotations

import numpy as np
import pytest

from quality_sets import KINDS, grasp_set, oracle_grasps, qhull_quality, random_wrench_sets
from sqgrasp import _core, quality
from sqgrasp.quality import GraspWrenchSpace

METHODS = ("fast", "hull")


def _batch(sets: list[np.ndarray], method: str, volume: bool, threads: int = 1) -> dict[str, np.ndarray]:
    m = _core.QualityMethod.Fast if method == "fast" else _core.QualityMethod.Hull
    return _core.quality_batch(sets, m, volume, threads=threads)


# ---------------------------------------------------------------------------------------- analytic


@pytest.mark.parametrize("method", METHODS)
def test_six_frictionless_axis_contacts_are_not_force_closure(method: str) -> None:
    e = np.eye(3)
    points = np.concatenate([e, -e])
    ws = GraspWrenchSpace(points, -points, 0.0, method=method)
    assert ws.epsilon == 0.0 and ws.volume == 0.0 and not ws.force_closure
    assert ws.rank == 3  # forces only, no torques
    assert len(ws.wrenches) == 6  # one wrench per frictionless contact


@pytest.mark.parametrize("method", METHODS)
def test_three_contacts_on_the_equator_close(method: str) -> None:
    a = 2 * np.pi * np.arange(3) / 3
    p = np.stack([np.cos(a), np.sin(a), np.zeros(3)], axis=1)
    ws = GraspWrenchSpace(p, -p, 0.5, method=method)
    assert ws.force_closure and ws.epsilon > 1e-3 and ws.volume > 0
    assert ws.epsilon == pytest.approx(quality.epsilon(p, -p, 0.5, method="hull"), abs=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_six_lines_of_frictionless_contacts_by_hand(method: str) -> None:
    # Derivation in tests/cpp/test_quality.cpp (SixLinesOfFrictionlessContactsByHand): the hull is a
    # linear image of the cross-polytope; epsilon = 1/sqrt(3 + 12/b^2), volume = b^3 64/720, b = h/R.
    h = 0.5
    lines = [((1, 0, 0), (0, 0, 0)), ((0, 1, 0), (0, 0, 0)), ((0, 0, 1), (0, 0, 0)),
             ((1, 0, 0), (0, h, 0)), ((0, 1, 0), (0, 0, h)), ((0, 0, 1), (h, 0, 0))]
    points, normals = [], []
    for d, q in lines:
        d, q = np.array(d, float), np.array(q, float)
        t = np.sqrt(1 - q @ q)
        points += [q - t * d, q + t * d]
        normals += [d, -d]
    ws = GraspWrenchSpace(points, normals, 0.0, method=method)
    assert ws.epsilon == pytest.approx(1 / np.sqrt(51), abs=1e-9)
    assert ws.volume == pytest.approx(1 / 90, abs=1e-9)
    qe, qv = qhull_quality(ws.wrenches)
    assert qe == pytest.approx(1 / np.sqrt(51), abs=1e-9) and qv == pytest.approx(1 / 90, abs=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_cross_polytope_and_worst_wrench(method: str) -> None:
    w = np.concatenate([np.eye(6), -np.eye(6)])
    ws = GraspWrenchSpace.from_wrenches(w, method=method)
    assert ws.epsilon == pytest.approx(1 / np.sqrt(6), abs=1e-12)
    assert ws.volume == pytest.approx(64 / 720, abs=1e-12)
    u = ws.worst_wrench
    assert np.linalg.norm(u) == pytest.approx(1.0) and (w @ u).max() == pytest.approx(ws.epsilon, abs=1e-12)
    # the nearest facets of the cross-polytope are the 64 planes s . x = 1, normals s / sqrt(6)
    np.testing.assert_allclose(np.abs(u), 1 / np.sqrt(6), atol=1e-12)


# ------------------------------------------------------------------------------ against scipy/qhull


def test_fast_and_hull_equal_qhull_on_5000_random_and_adversarial_sets() -> None:
    sets = random_wrench_sets(5000, seed=2024)
    kinds = np.array([KINDS[i % len(KINDS)] for i in range(len(sets))])
    ref = np.array([qhull_quality(w) for w in sets])
    fast = _batch(sets, "fast", volume=False)
    fast_v = _batch(sets, "fast", volume=True, threads=2)
    # The exact CGAL hull costs ~0.1 s of CPU a set on these sets (it was 70 % of the Python suite's time
    # on all 5,000); every 5th set (5 is prime to the 8 kinds, so 125 of each kind) keeps every kind and
    # the fast method is still compared with qhull on all of them.
    sub = np.arange(0, len(sets), 5)
    assert set(kinds[sub]) == set(KINDS)
    hull = _batch([sets[i] for i in sub], "hull", volume=True, threads=2)
    for name, got, idx in (("fast", fast["epsilon"], np.arange(len(sets))),
                           ("fast+volume", fast_v["epsilon"], np.arange(len(sets))), ("hull", hull["epsilon"], sub)):
        err = np.abs(got - ref[idx, 0])
        worst = idx[err.argmax()]
        assert err.max() <= 1e-9, f"{name}: set {worst} ({kinds[worst]}) off by {err.max():.3g}"
    np.testing.assert_array_equal(fast["force_closure"][sub], hull["force_closure"])
    np.testing.assert_array_equal(fast["epsilon"], fast_v["epsilon"])  # epsilon does not depend on the volume
    # Both outcomes are well represented in every kind (tiny mu: nearly frictionless, rarely closes).
    for k in KINDS:
        rate = fast["force_closure"][kinds == k].mean()
        assert (0.005 if k == "tiny_mu" else 0.2) <= rate <= 0.95, (k, rate)
    # Volumes: relative 1e-9 where the hull is a real 6-D body. The adversarial sets include slivers
    # of volume ~1e-26, which only an absolute bound makes sense for; and the fast hull leaves out
    # wrenches within its tolerance (1e-10 of the scale) of a facet, which moves the volume by up to
    # tol x area: relative 2e-8 on a thin near-duplicate hull of volume 0.003.
    vq = ref[:, 1]
    real = vq[sub] > 1e-6
    assert real.sum() > 300
    rel = np.abs(hull["volume"][real] - vq[sub][real]) / vq[sub][real]
    assert rel.max() <= 1e-9, f"hull volume off by {rel.max():.3g} (relative)"
    random = (vq > 1e-6) & (kinds == "random")
    assert random.sum() > 400
    rel = np.abs(fast_v["volume"][random] - vq[random]) / vq[random]
    assert rel.max() <= 1e-9, f"fast volume off by {rel.max():.3g} (relative) on a random set"
    for name, got, idx in (("fast", fast_v["volume"], np.arange(len(sets))), ("hull", hull["volume"], sub)):
        err = np.abs(got - vq[idx]) / np.maximum(1.0, vq[idx])
        worst = idx[err.argmax()]
        assert err.max() <= 1e-9, f"{name} volume off by {err.max():.3g} on set {worst} ({kinds[worst]})"


def test_every_oracle_grasp_equals_qhull_and_graspit_where_its_qhull_worked() -> None:
    grasps = oracle_grasps()
    assert len(grasps) == 360
    rows = []
    for g in grasps:
        w = quality.wrenches(g["points"], g["normals"], g["mu"], torque_scale=g["R"])
        e_ref, v_ref = qhull_quality(w)
        fast = GraspWrenchSpace.from_wrenches(w, method="fast")
        hull = GraspWrenchSpace.from_wrenches(w, method="hull")
        assert fast.epsilon == pytest.approx(e_ref, abs=1e-9), g["grasp_id"]
        assert hull.epsilon == pytest.approx(e_ref, abs=1e-9), g["grasp_id"]
        assert fast.volume == pytest.approx(v_ref, rel=1e-9, abs=1e-12), g["grasp_id"]
        assert hull.volume == pytest.approx(v_ref, rel=1e-9, abs=1e-12), g["grasp_id"]
        rows.append((g["grasp_id"], fast.epsilon, g["epsilon"], g["epsilon_raw"]))
    ours, theirs, raw = (np.array([r[i] for r in rows]) for i in (1, 2, 3))
    diff = np.abs(ours - theirs)
    # GraspIt!'s qhull runs with joggle and centrum merging (Qx QJ C-0.0001): ~1e-7 noise, a few ~1e-4
    # moves, and a topology error on near-degenerate sets, which it reports as -1 (not force closure).
    assert (diff <= 1e-6).sum() >= 350
    failed = (raw == -1) & (ours > 1e-3)
    assert failed.sum() >= 1  # grasp 83: GraspIt!'s qhull failed on a force-closure grasp
    assert np.all(diff[~failed] <= 1e-3)


# -------------------------------------------------------------------------------------- invariances


def _random_grasps(count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    rng = np.random.default_rng(seed)
    return [grasp_set(rng, "random", contacts=int(rng.integers(3, 9))) for _ in range(count)]


@pytest.mark.parametrize("method", METHODS)
def test_rigid_and_scale_invariance(method: str) -> None:
    rng = np.random.default_rng(9)
    count = 120 if method == "fast" else 25
    closed = 0
    for p, n, mu, r in _random_grasps(count, seed=10):
        e0 = quality.epsilon(p, n, mu, torque_scale=r, method=method)
        closed += e0 > 0
        t = rng.normal(size=3) * 50
        assert quality.epsilon(p + t, n, mu, center=t, torque_scale=r, method=method) == pytest.approx(e0, abs=1e-9)
        # GraspIt!'s tangent frame is tied to X: rotations about X keep every pyramid edge.
        a = rng.uniform(-np.pi, np.pi)
        rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
        assert quality.epsilon(p @ rx.T, n @ rx.T, mu, torque_scale=r, method=method) == pytest.approx(e0, abs=1e-9)
        s = rng.uniform(0.1, 10)
        assert quality.epsilon(p * s, n, mu, torque_scale=r * s, method=method) == pytest.approx(e0, abs=1e-9)
    assert closed >= count // 4


def test_adding_a_contact_never_lowers_epsilon() -> None:
    rng = np.random.default_rng(12)
    for p, n, mu, r in _random_grasps(150, seed=13):
        e0 = quality.epsilon(p, n, mu, torque_scale=r)
        p2, n2, mu2, _ = grasp_set(rng, "random", contacts=1)
        p2 = p2 / np.linalg.norm(p2) * np.linalg.norm(p, axis=1).mean()  # on the same scale
        e1 = quality.epsilon(np.concatenate([p, p2]), np.concatenate([n, n2]), np.concatenate([mu, mu2]),
                             torque_scale=r)
        assert e1 >= e0 - 1e-9


def test_rotation_about_other_axes_changes_the_pyramids() -> None:
    # Not an invariance: the pyramid's edges follow X, so rotating about Z moves them (a little).
    p, n, mu, r = _random_grasps(1, seed=21)[0]
    rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    w0 = quality.wrenches(p, n, mu, torque_scale=r)
    w1 = quality.wrenches(p @ rz.T, n @ rz.T, mu, torque_scale=r)
    rot6 = np.kron(np.eye(2), rz)
    assert not np.allclose(w0 @ rot6.T, w1)


# ------------------------------------------------------------------------------------- degenerate


@pytest.mark.parametrize("method", METHODS)
def test_degenerate_sets_give_zero_quietly(method: str) -> None:
    p, n, mu, r = _random_grasps(1, seed=4)[0]
    cases = {
        "no contacts": (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)),
        "one": (p[:1], n[:1], mu[:1]),
        "two": (p[:2], n[:2], mu[:2]),
        "duplicates": (np.repeat(p[:2], 3, axis=0), np.repeat(n[:2], 3, axis=0), np.repeat(mu[:2], 3)),
        "frictionless": (p[:4], n[:4], np.zeros(4)),
    }
    for name, (pp, nn, mm) in cases.items():
        ws = GraspWrenchSpace(pp, nn, mm, torque_scale=r, method=method)
        assert ws.epsilon == 0.0 and not ws.force_closure, name
        assert np.isfinite(ws.volume) and ws.rank < 6, name
    assert GraspWrenchSpace(np.zeros((0, 3)), np.zeros((0, 3)), 0.5, method=method).rank == -1
    assert GraspWrenchSpace.from_wrenches(np.zeros((0, 6)), method=method).epsilon == 0.0


# ---------------------------------------------------------------------------------------- the API


def test_wrenches_layout_and_normalised_normals() -> None:
    p = np.array([[10.0, 0, 0], [0, 10, 0]])
    n = np.array([[-3.0, 0, 0], [0, -1, 0]])
    w = quality.wrenches(p, n, [0.5, 0.0], center=(1, 2, 3), torque_scale=10.0, cone_edges=6)
    assert w.shape == (7, 6)
    np.testing.assert_allclose(w[:6, :3] @ [-1, 0, 0], 1.0)  # unit normal height after normalising
    np.testing.assert_allclose(w[6, :3], [0, -1, 0])
    np.testing.assert_allclose(w[6, 3:], np.cross(p[1] - [1, 2, 3], [0, -1, 0]) / 10.0)
    # tangent frame of n = -X is GraspIt!'s special case: t1 = n x Z
    t1 = np.cross([-1.0, 0, 0], [0, 0, 1])
    np.testing.assert_allclose(w[0, :3], [-1, 0, 0] + 0.5 * t1)


def test_batch_matches_single_calls() -> None:
    sets = random_wrench_sets(40, seed=3, kinds=("random",))
    out = _batch(sets, "fast", volume=True)
    assert out["seconds"].shape == (1, 40) and np.all(out["seconds"] > 0)
    for w, e, v in zip(sets, out["epsilon"], out["volume"]):
        ws = GraspWrenchSpace.from_wrenches(w)
        assert ws.epsilon == e and ws.volume == v


def test_bad_input_names_the_argument() -> None:
    p = np.array([[1.0, 0, 0], [-1, 0, 0]])
    n = -p
    with pytest.raises(ValueError, match="points must be finite"):
        quality.epsilon([[np.nan, 0, 0], [1, 0, 0]], n, 0.5)
    with pytest.raises(ValueError, match="normals must be finite"):
        quality.epsilon(p, [[np.inf, 0, 0], [1, 0, 0]], 0.5)
    with pytest.raises(ValueError, match="normals must have one row per point"):
        quality.epsilon(p, n[:1], 0.5)
    with pytest.raises(ValueError, match="points must have shape"):
        quality.epsilon(np.zeros((2, 2)), n, 0.5)
    with pytest.raises(ValueError, match=r"normals\[1\] = \[0.0, 0.0, 0.0\] is zero"):
        quality.epsilon(p, [[1, 0, 0], [0, 0, 0]], 0.5)
    with pytest.raises(ValueError, match=r"friction\[0\] = -0.1 is out of range"):
        quality.epsilon(p, n, [-0.1, 0.5])
    with pytest.raises(ValueError, match="friction must be a scalar or have shape"):
        quality.epsilon(p, n, [0.5, 0.5, 0.5])
    with pytest.raises(ValueError, match="friction must be finite"):
        quality.epsilon(p, n, np.nan)
    with pytest.raises(ValueError, match="cone_edges = 2 is out of range"):
        quality.epsilon(p, n, 0.5, cone_edges=2)
    with pytest.raises(TypeError, match="cone_edges must be an integer"):
        quality.epsilon(p, n, 0.5, cone_edges=8.5)
    with pytest.raises(ValueError, match="torque_scale = 0.0 is out of range"):
        quality.volume(p, n, 0.5, torque_scale=0)
    with pytest.raises(ValueError, match="center must have shape"):
        quality.wrenches(p, n, 0.5, center=(0, 0))
    with pytest.raises(ValueError, match="method = 'exact' is not known"):
        GraspWrenchSpace(p, n, 0.5, method="exact")
    with pytest.raises(ValueError, match="wrenches must have shape"):
        GraspWrenchSpace.from_wrenches(np.zeros((8, 5)))
    with pytest.raises(ValueError, match="wrenches must be finite"):
        GraspWrenchSpace.from_wrenches(np.full((8, 6), np.inf))
    # the C++ layer names the argument too
    with pytest.raises(ValueError, match=r"contacts\[0\].mu = -1"):
        _core.contact_wrenches(p, n, np.array([-1.0, 0.5]), np.zeros(3), 1.0, 8)
    with pytest.raises(ValueError, match="same length"):
        _core.contact_wrenches(p, n, np.array([0.5]), np.zeros(3), 1.0, 8)
