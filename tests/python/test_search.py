"""sqgrasp.search (issue 18): the cross-entropy grasp search in the simulator -- deterministic, thread-count
independent, exactly the budget, never worse than its seeds, better than random where it should be, and
bad input refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

import sqgrasp
from sqgrasp.search import GraspCandidates, random_grasps, search_grasps, surface_pool


@pytest.fixture(scope="module")
def tester():
    return sqgrasp.GraspTester(sqgrasp.barrett_hand(), sqgrasp.Superquadric(1.0, 0.3))


class _Counting:
    """The real tester, counting the grasps it is asked to simulate."""

    def __init__(self, inner) -> None:
        self.inner, self.rows, self.calls = inner, 0, 0
        self.object, self.mesh = inner.object, inner.mesh

    def test_many(self, points, *args, **kwargs):
        self.rows += len(points)
        self.calls += 1
        return self.inner.test_many(points, *args, **kwargs)


def test_deterministic_for_a_seed_and_different_across_seeds(tester) -> None:
    a = search_grasps(tester, 60, seed=4)
    b = search_grasps(tester, 60, seed=4)
    c = search_grasps(tester, 60, seed=5)
    assert np.array_equal(a.evaluated.points, b.evaluated.points) and np.array_equal(a.evaluated.quality, b.evaluated.quality)
    assert a.quality == b.quality and np.array_equal(a.point, b.point) and a.roll == b.roll
    assert not np.array_equal(a.evaluated.points, c.evaluated.points)


def test_thread_count_does_not_change_the_result(tester) -> None:
    one = search_grasps(tester, 70, seed=2, threads=1)
    two = search_grasps(tester, 70, seed=2, threads=2)
    assert np.array_equal(one.evaluated.quality, two.evaluated.quality)
    assert np.array_equal(one.evaluated.rolls, two.evaluated.rolls) and one.quality == two.quality


@pytest.mark.parametrize("budget", [1, 7, 25, 33, 101])
def test_the_budget_counts_simulations_exactly(tester, budget) -> None:
    counting = _Counting(tester)
    r = search_grasps(counting, budget, seed=1)
    assert counting.rows == budget == r.simulations == len(r.history) == sum(r.generation_sizes)
    assert counting.calls == r.generations  # one batch per generation
    assert np.array_equal(r.history, np.maximum.accumulate(r.evaluated.quality))
    assert r.quality == r.history[-1] == r.evaluated.quality.max()
    counting = _Counting(tester)
    assert random_grasps(counting, budget, seed=1).simulations == counting.rows == budget


def test_the_best_grasp_replays_to_its_quality(tester) -> None:
    r = search_grasps(tester, 50, seed=0)
    again = tester.test(r.point, r.normal, r.roll, r.spread)
    assert again.quality == r.quality and again.status == r.status
    assert 0.0 <= r.spread <= math.pi / 2 and 0.0 <= r.roll < 2 * math.pi


def test_never_worse_than_its_best_seed(tester) -> None:
    # a strong seed (the best of 300 random grasps) among weak ones: the search keeps at least it
    rand = random_grasps(tester, 300, seed=9)
    order = np.argsort(rand.evaluated.quality)
    pick = np.concatenate([order[:5], order[-1:]])
    ev = rand.evaluated
    seeds = GraspCandidates(ev.points[pick], ev.normals[pick], ev.rolls[pick], ev.spreads[pick])
    for budget in (6, 20, 60):
        r = search_grasps(tester, budget, seed=3, seeds=seeds)
        assert r.best_seed_quality == pytest.approx(ev.quality[order[-1]], abs=0.0)
        assert r.quality >= r.best_seed_quality
        assert np.array_equal(r.evaluated.points[:6], seeds.points)  # seeds simulated first, as given
    # a GraspSet is a seed set too
    gs = sqgrasp.paper_protocol([(1.0, 0.3)], n_per_position=1).sample()
    assert search_grasps(tester, 20, seed=0, seeds=gs).quality >= search_grasps(tester, 16, seed=0, seeds=gs).best_seed_quality


def test_a_wrong_prior_costs_its_simulations_and_nothing_more(tester) -> None:
    # seeds that simulate badly (quality 0 or under 0.01, the best of the surface is ~0.48) must get no
    # weight: the seeded search's own grasps are then exactly the unseeded search's, cut short by the
    # seeds' number, so it never falls below the unseeded search at budget - len(seeds)
    rand = random_grasps(tester, 400, seed=99)
    q = rand.evaluated.quality
    pick = np.concatenate([np.flatnonzero((q > 0.0) & (q < 0.01))[:3], np.flatnonzero(q == 0.0)[:2]])
    assert len(pick) == 5 and 0.0 < q[pick].max() < 0.01
    ev = rand.evaluated
    bad = GraspCandidates(ev.points[pick], ev.normals[pick], ev.rolls[pick], ev.spreads[pick])
    for seed, budget in ((0, 120), (1, 61), (2, 23)):
        plain = search_grasps(tester, budget, seed=seed)
        seeded = search_grasps(tester, budget, seed=seed, seeds=bad)
        assert seeded.simulations == budget and np.array_equal(seeded.evaluated.points[:5], bad.points)
        assert np.array_equal(seeded.evaluated.points[5:], plain.evaluated.points[:budget - 5])
        assert np.array_equal(seeded.evaluated.rolls[5:], plain.evaluated.rolls[:budget - 5])
        assert np.array_equal(seeded.evaluated.spreads[5:], plain.evaluated.spreads[:budget - 5])
        assert seeded.quality >= plain.quality_at(budget - 5) > 0.1


def test_a_good_seed_steers_the_search(tester) -> None:
    # the other side: a strong seed is a parent (the seeded search's grasps differ from the plain one's
    # after the first generation, and it ends at least as good as the seed)
    rand = random_grasps(tester, 300, seed=9)
    best = int(np.argmax(rand.evaluated.quality))
    ev = rand.evaluated
    seeds = GraspCandidates(ev.points[best:best + 1], ev.normals[best:best + 1], ev.rolls[best:best + 1],
                            ev.spreads[best:best + 1])
    plain, seeded = search_grasps(tester, 60, seed=0), search_grasps(tester, 60, seed=0, seeds=seeds)
    first = seeded.generation_sizes[0] - 1
    assert np.array_equal(seeded.evaluated.points[1:first + 1], plain.evaluated.points[:first])
    assert not np.array_equal(seeded.evaluated.points[first + 1:], plain.evaluated.points[first:59])
    assert seeded.quality >= ev.quality[best]


def test_search_beats_random_at_equal_budget_on_a_paper_shape(tester) -> None:
    # the point of the search: at 150 simulations its median over seeds is above random's
    s = [search_grasps(tester, 150, seed=k).quality for k in range(3)]
    r = [random_grasps(tester, 150, seed=k).quality for k in range(3)]
    assert np.median(s) > np.median(r), (s, r)


def test_the_pool_lies_on_the_surface(tester) -> None:
    sq = tester.object
    pool = surface_pool(tester, size=500, seed=0)
    assert np.allclose(sq.inside_outside(pool.points), 1.0, atol=1e-6)
    assert np.allclose(np.linalg.norm(pool.normals, axis=1), 1.0)
    eta, omega = sq.angles(pool.points)
    assert np.allclose(pool.normals, sq.normal(eta, omega), atol=1e-6)
    assert pool.extent == pytest.approx(180.0, rel=1e-3)


@pytest.mark.parametrize("budget, exc", [(0, ValueError), (-5, ValueError), (10**8, ValueError), (2.5, TypeError),
                                         (True, TypeError), ("10", TypeError), (None, TypeError)])
def test_bad_budgets_are_refused(tester, budget, exc) -> None:
    with pytest.raises(exc, match="budget"):
        search_grasps(tester, budget)
    with pytest.raises(exc, match="budget"):
        random_grasps(tester, budget)


def test_bad_options_and_seeds_are_refused(tester) -> None:
    sq = tester.object
    p, n = sq.surface_point([0.1, 0.2], [0.3, 0.4]), sq.normal([0.1, 0.2], [0.3, 0.4])
    with pytest.raises(ValueError, match="more than budget = 1"):
        search_grasps(tester, 1, seeds=(p, n, [0.0, 0.0], [0.5, 0.5]))
    with pytest.raises(ValueError, match="normals must be unit"):
        search_grasps(tester, 5, seeds=(p, 2 * n, [0.0, 0.0], [0.5, 0.5]))
    with pytest.raises(ValueError, match="rolls must have shape"):
        search_grasps(tester, 5, seeds=(p, n, [0.0], [0.5, 0.5]))
    with pytest.raises(TypeError, match="seeds must be"):
        search_grasps(tester, 5, seeds="grasps")
    with pytest.raises(ValueError, match="population"):
        search_grasps(tester, 5, population=1)
    with pytest.raises(ValueError, match="elite_fraction"):
        search_grasps(tester, 5, elite_fraction=0.0)
    with pytest.raises(ValueError, match="seed"):
        search_grasps(tester, 5, seed=-1)


def test_a_screen_chooses_where_the_simulations_go(tester) -> None:
    pool = surface_pool(tester, seed=0)
    target = pool.points[np.argmax(pool.points[:, 2])]  # a screen that prefers grasps near the top

    def near_top(g: GraspCandidates) -> np.ndarray:
        return -np.linalg.norm(g.points - target, axis=1)

    plain = search_grasps(tester, 96, 0, pool=pool, threads=2)
    screened = search_grasps(tester, 96, 0, pool=pool, threads=2, screen=near_top)
    assert screened.simulations == plain.simulations == 96
    later = slice(plain.generation_sizes[0], None)  # the first generation is not screened: the same in both
    assert np.array_equal(screened.evaluated.points[:plain.generation_sizes[0]], plain.evaluated.points[:plain.generation_sizes[0]])
    d_plain = np.linalg.norm(plain.evaluated.points[later] - target, axis=1)
    d_screened = np.linalg.norm(screened.evaluated.points[later] - target, axis=1)
    assert np.median(d_screened) < 0.8 * np.median(d_plain)
    one = search_grasps(tester, 96, 0, pool=pool, threads=1, screen=near_top)
    assert np.array_equal(one.evaluated.points, screened.evaluated.points) and one.quality == screened.quality
    with pytest.raises(TypeError, match="screen must be"):
        search_grasps(tester, 20, 0, pool=pool, screen=3)
    with pytest.raises(ValueError, match="screen_factor"):
        search_grasps(tester, 20, 0, pool=pool, screen=near_top, screen_factor=0)
    with pytest.raises(ValueError, match="screen returned shape"):
        search_grasps(tester, 40, 0, pool=pool, screen=lambda g: np.zeros(3))
