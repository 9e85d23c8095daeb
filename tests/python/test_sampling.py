"""Sampling protocols: the paper's counts, determinism across workers and chunk order, ranges, bad input."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

import sqgrasp
from sqgrasp import sampling
from sqgrasp.sampling import GraspSet, SamplingProtocol


def test_paper_protocol_counts_and_positions() -> None:
    proto = sampling.paper_protocol()
    assert proto.n_positions == 16
    assert len(proto.shapes) == 9 and list(proto.shapes) == sqgrasp.paper_training_set()
    assert proto.n_grasps == 14_400
    pos = proto.positions
    pole = np.isclose(pos[:, 0], math.pi / 2)
    assert pole.sum() == 1  # the pole once
    np.testing.assert_allclose(sorted(set(np.round(pos[~pole, 0], 12))), [k * math.pi / 10 for k in range(5)])
    np.testing.assert_allclose(sorted(set(np.round(pos[~pole, 1], 12))), [0, math.pi / 4, math.pi / 2])
    g = proto.sample()
    assert len(g) == 14_400
    for e1, e2 in proto.shapes:
        assert np.sum((g.e1 == e1) & (g.e2 == e2)) == 1600
    assert len(np.unique(g.chunk_id)) == 9 * 16
    assert np.all(np.bincount(g.chunk_index) == 100)


def test_fig3_and_noise_counts() -> None:
    f3 = sampling.fig3_protocol()
    assert f3.shapes == ((1.0, 1.0), (1.0, 0.2))
    assert f3.n_positions == 16 * 9 and f3.n_grasps == 7200
    g = f3.sample()
    assert np.sum(g.e2 == 0.2) == 3600
    assert np.sum(np.isclose(f3.positions[:, 0], math.pi / 2)) == 16  # the pole samples are kept
    assert sampling.fig3_positions(keep_pole_duplicates=False).shape == (8 * 16 + 1, 2)
    lon = np.sort(np.remainder(f3.positions[:16, 1], 2 * math.pi))
    np.testing.assert_allclose(lon, np.arange(16) * 2 * math.pi / 16, atol=1e-12)

    nz = sampling.noise_protocol()
    g = nz.sample()
    assert len(g) == 160 and nz.shapes == ((1.0, 1.0),)
    np.testing.assert_array_equal(g.spread, math.pi / 3)
    assert len(np.unique(g.roll)) == 160
    # evenly spread over the sphere: every octant gets about 20 of the 160 positions
    octant = (g.points > 0).astype(int) @ np.array([1, 2, 4])
    assert np.all(np.abs(np.bincount(octant, minlength=8) - 20) <= 3)
    np.testing.assert_allclose(np.linalg.norm(g.points, axis=1), 90.0, atol=1e-9)


def test_samples_in_range_and_geometry() -> None:
    g = sampling.paper_protocol().sample()
    assert np.all((g.roll >= 0) & (g.roll < 2 * math.pi))
    assert np.all((g.spread >= 0) & (g.spread <= math.pi / 2))
    assert np.all((g.eta >= 0) & (g.eta <= math.pi / 2) & (g.omega >= 0) & (g.omega <= math.pi / 2))
    assert g.roll.std() > 1.5 and g.spread.std() > 0.4  # really spread over the ranges
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", g.points, g.normals) > 0)  # outward
    for e1, e2 in g.shapes:
        m = (g.e1 == e1) & (g.e2 == e2)
        sq = sqgrasp.Superquadric(e1, e2)
        np.testing.assert_allclose(sq.inside_outside(g.points[m]), 1.0, atol=1e-9)
        np.testing.assert_allclose(g.points[m], sq.surface_point(g.eta[m], g.omega[m]), atol=1e-12)
        np.testing.assert_allclose(g.normals[m], sq.normal(g.eta[m], g.omega[m]), atol=1e-12)


def test_same_seed_same_grasps_any_order_and_workers() -> None:
    proto = sampling.paper_protocol(seed=7)
    ref = proto.sample()
    assert ref.equals(proto.sample(workers=2))
    chunks = proto.chunks()
    random.Random(3).shuffle(chunks)
    assert GraspSet.concat([c.sample() for c in chunks], sort=True).equals(ref)
    # a chunk's grasps depend on its key, not on which other chunks or shapes are in the protocol
    one = sampling.paper_protocol(shapes=[(1.0, 1.7)], seed=7)
    m = (ref.e1 == 1.0) & (ref.e2 == 1.7)
    np.testing.assert_array_equal(one.sample().roll, ref.roll[m])
    c = chunks[5]
    assert proto.chunk(c.id).key == c.key
    np.testing.assert_array_equal(c.rng().random(3), c.rng().random(3))


def test_different_seeds_differ() -> None:
    a = sampling.paper_protocol(seed=0).sample()
    b = sampling.paper_protocol(seed=1).sample()
    assert not np.any(a.roll == b.roll)
    np.testing.assert_array_equal(a.points, b.points)
    c = sampling.fig3_protocol(seed=0).sample()  # other protocol, same shape and position: another stream
    d = sampling.SamplingProtocol("other", ((1.0, 1.0),), [[0.0, 0.0]], 25, seed=0).sample()
    assert c.eta[0] == 0.0 and c.omega[0] == 0.0 and c.e1[0] == 1.0 and c.e2[0] == 1.0
    assert not np.array_equal(d.roll, c.roll[:25])


def test_chunk_ids_stable_and_safe() -> None:
    ids = [c.id for c in sampling.paper_protocol().chunks()]
    assert ids[0] == "paper-s00-p000" and ids[-1] == "paper-s08-p015"
    assert len(set(ids)) == len(ids)
    assert all(all(ch.isalnum() or ch in "-_." for ch in i) for i in ids)


def test_custom_grid_and_random_positions() -> None:
    proto = sampling.grid_protocol([(0.5, 1.5), (1.2, 0.4)], [0.0, 0.5, math.pi / 2], [0.0, 1.0, 2.0, -1.0], 3,
                                   roll_range=(0.0, math.pi), spread_range=(0.2, 0.3), seed=4, name="mine")
    assert proto.n_positions == 2 * 4 + 1 and proto.n_grasps == 2 * 9 * 3
    g = proto.sample()
    assert np.all((g.roll >= 0) & (g.roll <= math.pi)) and np.all((g.spread >= 0.2) & (g.spread <= 0.3))
    assert g.chunk_id[0] == "mine-s00-p000"
    r = sampling.random_positions(500, seed=2, octant=True)
    assert r.shape == (500, 2) and np.all((r >= 0) & (r <= math.pi / 2))
    np.testing.assert_array_equal(r, sampling.random_positions(500, seed=2, octant=True))
    full = sampling.random_positions(2000, seed=1)
    assert abs(np.mean(np.sin(full[:, 0]))) < 0.05 and full[:, 1].min() < -3 and full[:, 1].max() > 3
    fib = sampling.fibonacci_positions(160)
    assert fib.shape == (160, 2) and np.all(np.abs(fib[:, 0]) <= math.pi / 2) and np.all(np.abs(fib[:, 1]) <= math.pi)
    cols = g.columns()
    assert set(cols) >= {"e1", "e2", "eta", "omega", "roll", "spread", "px", "nz", "chunk_id"}
    assert g.features().shape == (len(g), 9)
    assert len(g.subset(g.e1 == 0.5)) == 27


@pytest.mark.parametrize("kwargs, match", [
    ({"shapes": [(0.0, 1.0)]}, "e1"),
    ({"shapes": [(1.0, 2.5)]}, "e2"),
    ({"shapes": []}, "at least one"),
    ({"shapes": [(1.0, 1.0), (1.0, 1.0)]}, "distinct"),
    ({"positions": [[2.0, 0.0]]}, "eta"),
    ({"positions": [[0.0, 4.0]]}, "omega"),
    ({"positions": [[0.0, 0.0], [0.0, 0.0]]}, "distinct"),
    ({"positions": np.zeros((0, 2))}, "at least one"),
    ({"n_per_position": 0}, "n_per_position"),
    ({"spread_range": (0.5, 0.1)}, "out of order"),
    ({"spread_range": (0.0, 4.0)}, r"spread_range\[1\]"),
    ({"seed": -1}, "seed"),
    ({"name": "a/b"}, "name"),
])
def test_bad_protocols(kwargs: dict, match: str) -> None:
    base = {"name": "t", "shapes": [(1.0, 1.0)], "positions": [[0.0, 0.0]], "n_per_position": 2}
    base.update(kwargs)
    with pytest.raises(ValueError, match=match):
        SamplingProtocol(**base)
    with pytest.raises(ValueError, match="chunk_id"):
        sampling.paper_protocol().chunk("nope")
