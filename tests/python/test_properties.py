"""Property-based tests (hypothesis) of the public API: garbage in gives ValueError/TypeError or a
result with a status, never a crash or a NaN that claims success; valid random input keeps the
invariants (no NaN, epsilon >= 0 and 0 without force closure, features on their unit circles,
determinism)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import sqgrasp
from sqgrasp import Superquadric, quality
from sqgrasp.features import grasp_features

# derandomize: the same examples on every run, so CI cannot fail on a draw it never had before (a failure
# found by a local run with other settings becomes an explicit case instead).
SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
anything = st.one_of(
    st.none(), st.booleans(), st.text(max_size=3), st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10**6, 10**6), st.lists(st.floats(allow_nan=True), max_size=4),
    hnp.arrays(np.float64, hnp.array_shapes(max_dims=3, max_side=4), elements=st.floats(allow_nan=True, allow_infinity=True)),
)
exponent = st.floats(0.05, 2.0)


@pytest.fixture(scope="module")
def tester():
    return sqgrasp.GraspTester(sqgrasp.barrett_hand(), Superquadric(1.0, 0.5).mesh(10), compute_volume=False)


@SETTINGS
@given(anything, anything)
def test_superquadric_garbage(e1, e2) -> None:
    try:
        sq = Superquadric(e1, e2)
    except (ValueError, TypeError):
        return
    assert 0 < sq.e1 <= 2 and 0 < sq.e2 <= 2


@SETTINGS
@given(exponent, exponent, hnp.arrays(np.float64, st.integers(1, 20), elements=st.floats(-1.6, 1.6)),
       hnp.arrays(np.float64, st.integers(1, 20), elements=st.floats(-3.2, 3.2)))
def test_superquadric_points_on_surface(e1, e2, eta, omega) -> None:
    n = min(len(eta), len(omega))
    sq = Superquadric(e1, e2)
    if np.any(np.abs(eta[:n]) > np.pi / 2):  # beyond the latitude range: refused, never a far-side point
        with pytest.raises(ValueError, match="outside the latitude range"):
            sq.surface_point(eta[:n], omega[:n])
        eta = np.clip(eta, -np.pi / 2, np.pi / 2)
    p = sq.surface_point(eta[:n], omega[:n])
    assert np.all(np.isfinite(p))
    np.testing.assert_allclose(sq.inside_outside(p), 1.0, atol=1e-7)
    nrm = sq.normal(eta[:n], omega[:n])
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=-1), 1.0, atol=1e-9)


@SETTINGS
@given(anything, anything, anything)
def test_quality_garbage(points, normals, friction) -> None:
    try:
        e = quality.epsilon(points, normals, friction)
    except (ValueError, TypeError):
        return
    assert np.isfinite(e) and e >= 0.0


@SETTINGS
@given(st.integers(1, 8), st.floats(0.0, 1.5), st.integers(0, 2**32 - 1))
@example(n=7, mu=7.007265687458825e-11, seed=0)  # CI, 2026-12-22: 5.5e-12 with 7 contacts, 0 with 8
def test_quality_invariants(n, mu, seed) -> None:
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    e = quality.epsilon(p, -p, mu)
    assert np.isfinite(e) and e >= 0.0
    if n <= 2 or mu == 0.0 and n < 7:
        assert e == 0.0  # fewer than 7 affinely independent wrenches: no force closure
    # Adding a contact never lowers epsilon.
    q = rng.normal(size=3)
    q /= np.linalg.norm(q)
    # Within the quality's tolerance: the fast hull decides visibility to 1e-10 of the wrenches' scale,
    # so a nearly frictionless, barely closing set may read 5e-12 with 7 contacts and 0 with 8 (found by
    # hypothesis, mu = 7e-11).
    assert quality.epsilon(np.vstack([p, q]), np.vstack([-p, -q]), mu) >= e - 1e-9


@SETTINGS
@given(anything, anything, anything, anything)
def test_tester_garbage(tester, point, normal, roll, spread) -> None:
    try:
        r = tester.test(point, normal, roll, spread)
    except (ValueError, TypeError):
        return
    assert r.status in sqgrasp.STATUS_NAMES
    assert np.isfinite(r.quality) and r.quality >= 0.0


@SETTINGS
@given(st.floats(-1.57, 1.57), st.floats(-3.14, 3.14), st.floats(-10, 10), st.floats(0, 1.57))
def test_tester_valid_invariants(tester, eta, omega, roll, spread) -> None:
    sq = Superquadric(1.0, 0.5)
    p, n = sq.surface_point(eta, omega), sq.normal(eta, omega)
    r = tester.test(p, n, roll, spread)
    assert r.status in ("ok", "no_contact", "start_in_collision")
    assert np.isfinite(r.quality) and r.quality >= 0.0
    assert np.all(np.isfinite(r.joints)) and np.all(np.isfinite(r.palm_pose))
    assert r.min_gap >= 0.0
    assert np.all(np.linalg.norm(r.contact_normals, axis=1) > 0.999)
    again = tester.test(p, n, roll, spread)
    assert again.quality == r.quality and np.array_equal(again.joints, r.joints)


@SETTINGS
@given(exponent, exponent, st.integers(1, 30), st.integers(0, 2**32 - 1))
def test_features_on_unit_circles(e1, e2, n, seed) -> None:
    rng = np.random.default_rng(seed)
    sq = Superquadric(e1, e2)
    pts = sq.surface_point(rng.uniform(-1.5, 1.5, n), rng.uniform(-3, 3, n))
    X = grasp_features(e1, e2, pts, rng.uniform(-10, 10, n), rng.uniform(0, 1.57, n))
    assert X.shape == (n, 9) and np.all(np.isfinite(X))
    np.testing.assert_allclose(np.linalg.norm(X[:, 2:5], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(X[:, 5] ** 2 + X[:, 6] ** 2, 1.0, atol=1e-12)
    np.testing.assert_allclose(X[:, 7] ** 2 + X[:, 8] ** 2, 1.0, atol=1e-12)


@SETTINGS
@given(st.integers(0, 5), st.sampled_from([np.float32, np.int64, np.float64]), st.booleans())
def test_batch_dtypes_and_layouts(tester, n, dtype, strided) -> None:
    sq = Superquadric(1.0, 0.5)
    eta = np.linspace(-1, 1, max(n, 1))[:n]
    p, nr = sq.surface_point(eta, 0.3), sq.normal(eta, 0.3)
    rolls, spreads = np.zeros(n, dtype=dtype), np.zeros(n, dtype=dtype)
    if strided:
        p = np.asfortranarray(p)
        rolls = np.repeat(rolls, 2)[::2]
    b = tester.test_many(p, nr, rolls, spreads, threads=1)
    assert len(b) == n and np.all(np.isfinite(b.quality))
