"""The exact convex-part distance queries change no result: the tester's output on 2,853 fixed grasps
(nine paper shapes, two thin-exponent shapes and a non-convex bumpy sphere) equals the dump written by
the FCL distance path (benchmarks/dump_tester_results.py --reference): same status, links in contact,
number and order of contacts, sweep iterations and distance queries; joints, poses and contacts equal to
rounding."""

from __future__ import annotations

import pathlib
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import dump_tester_results as dump  # noqa: E402

BASELINE = ROOT / "tests" / "python" / "data" / "tester_baseline.npz"


@pytest.fixture(scope="module")
def results():
    return dump.with_current_keys(dict(np.load(BASELINE))), dump.run(threads=2)


def test_same_requests(results) -> None:
    # Points and normals come from numpy's vectorised cos/sin/power, whose last bits depend on the CPU's
    # SIMD kernels (the baseline was dumped on an Intel Xeon; an AMD EPYC differs by 1e-14 mm): the same
    # requests to rounding, the random draws bit for bit.
    base, new = results
    for k in ("shape", "rolls", "spreads"):
        np.testing.assert_array_equal(base[k], new[k], err_msg=k)
    for k in ("points", "normals"):
        np.testing.assert_allclose(new[k], base[k], rtol=0, atol=1e-11, err_msg=k)


def test_discrete_outcomes_identical(results) -> None:
    base, new = results
    assert len(base["status"]) >= 2000
    for k in ("status", "link_mask", "num_contacts", "close_iterations", "distance_queries"):
        bad = np.nonzero(base[k] != new[k])[0]
        assert len(bad) == 0, f"{k} differs in grasps {bad[:10].tolist()}"


def test_configurations_equal_to_rounding(results) -> None:
    base, new = results
    for k in ("dofs", "joints", "palm_position", "approach_distance", "min_gap"):
        np.testing.assert_allclose(new[k], base[k], rtol=0, atol=1e-9, err_msg=k)


def test_contacts_equal_to_rounding(results) -> None:
    base, new = results
    np.testing.assert_array_equal(new["contact_grasp"], base["contact_grasp"])
    np.testing.assert_array_equal(new["contact_link"], base["contact_link"])
    np.testing.assert_allclose(new["contact_position"], base["contact_position"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(new["contact_normal"], base["contact_normal"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(new["contact_gap"], base["contact_gap"], rtol=0, atol=1e-9)
