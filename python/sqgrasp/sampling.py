"""Grasp sampling protocols (the paper's §III.C and §V): where on each shape the palm starts and which
(roll, spread) it tries, reproducibly from a seed.

A `SamplingProtocol` is a list of shapes ((e1, e2) pairs for the paper's superquadrics, or any
sqgrasp.objects.ObjectSpec / GraspObject of a family with surface parameters), a list of positions (eta, omega) shared by every shape
(eq. (1)'s names: eta = latitude, omega = longitude; the paper's §III swaps them), the number of random
(roll, spread) pairs per position and their ranges. Its work splits into chunks, one shape x one position
each, with a stable id. Each chunk draws from its own random stream, derived from (seed, protocol name,
shape, position) with numpy's SeedSequence, so the same seed gives the same grasps whatever the number of
workers or the order chunks finish in; `GraspSet.concat(..., sort=True)` puts chunks back in order.

Ready-made protocols:

- `paper_protocol`: 16 positions over 1/8 of the surface (eta in {0, pi/10, ..., 4pi/10} x omega in
  {0, pi/4, pi/2}, plus the pole eta = pi/2 once), 100 random (roll in [0, 2pi), spread in [0, pi/2]) each:
  1,600 grasps a shape, 14,400 for the nine training shapes.
- `fig3_protocol`: 16 longitudes omega = k 2pi/16 x 9 latitudes eta = j (pi/2)/8, 25 random (roll, spread)
  each, 3,600 grasps a shape (the sphere and the rounded diamond e1 = 1, e2 = 0.2). The 16 positions with
  j = 8 all sit on the pole; they are kept, as the paper's 16 x 9 grid and its 3,600 grasps keep them.
- `noise_protocol`: the sphere, spread fixed at 60 degrees, random roll, 160 positions spread evenly over
  the whole surface (a Fibonacci lattice), one grasp each (§V, Fig. 7).
- `grid_protocol` and `SamplingProtocol` itself: any grid or list of positions and any (roll, spread)
  ranges on any list of shapes; `fibonacci_positions` and `random_positions` make position lists.
"""

from __future__ import annotations

import math
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any
from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from ._rng import stable_rng
from ._validate import finite_array, integer, real
from .objects import GraspObject, ObjectSpec
from .shapes import paper_training_set

__all__ = [
    "ChunkSpec", "GraspSet", "SamplingProtocol", "shape_key", "shape_spec", "fibonacci_positions", "fig3_positions", "fig3_protocol",
    "grid_positions", "grid_protocol", "noise_protocol", "paper_positions", "paper_protocol", "random_positions",
    "shape_grid", "shape_grid_protocol",
]

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi
_NAME = re.compile(r"^[A-Za-z0-9_.]+$")


@dataclass(frozen=True, eq=False)
class GraspSet:
    """N grasps as parallel arrays: shape (e1, e2), position (eta, omega), roll and spread (rad), the
    surface point (N, 3) in mm and its unit outward normal (N, 3) (approach = -normal), and the chunk each
    came from (`chunk_id` str and `chunk_index`, its place in its protocol's canonical order)."""

    e1: NDArray[np.float64]
    e2: NDArray[np.float64]
    eta: NDArray[np.float64]
    omega: NDArray[np.float64]
    roll: NDArray[np.float64]
    spread: NDArray[np.float64]
    points: NDArray[np.float64]
    normals: NDArray[np.float64]
    chunk_id: NDArray[np.str_]
    chunk_index: NDArray[np.int64]

    def __post_init__(self) -> None:
        n = len(self.e1)
        for name in ("e2", "eta", "omega", "roll", "spread", "chunk_id", "chunk_index"):
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},), got {getattr(self, name).shape}")
        for name in ("points", "normals"):
            if getattr(self, name).shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3), got {getattr(self, name).shape}")

    def __len__(self) -> int:
        return len(self.e1)

    @property
    def shapes(self) -> list[tuple[float, float]]:
        """The distinct (e1, e2) in order of first appearance."""
        seen: dict[tuple[float, float], None] = {}
        for a, b in zip(self.e1.tolist(), self.e2.tolist()):
            seen.setdefault((a, b), None)
        return list(seen)

    def features(self) -> NDArray[np.float64]:
        """The (N, 9) Table I feature vectors (see sqgrasp.features)."""
        from .features import grasp_features

        return grasp_features(self.e1, self.e2, self.points, self.roll, self.spread)

    def subset(self, index: Any) -> GraspSet:
        """The grasps at `index` (an index array, a slice or a boolean mask)."""
        return GraspSet(**{name: getattr(self, name)[index] for name in _FIELDS})

    def equals(self, other: GraspSet) -> bool:
        """True when every array is identical (bit for bit)."""
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in _FIELDS)

    def columns(self) -> dict[str, NDArray[Any]]:
        """A dict of 1-D columns (points and normals split into px, py, pz, nx, ny, nz), e.g. for Parquet."""
        out: dict[str, NDArray[Any]] = {n: getattr(self, n) for n in _FIELDS if n not in ("points", "normals")}
        for i, c in enumerate("xyz"):
            out[f"p{c}"] = self.points[:, i]
            out[f"n{c}"] = self.normals[:, i]
        return out

    @staticmethod
    def concat(sets: Iterable[GraspSet], sort: bool = False) -> GraspSet:
        """All the grasps of `sets` in one set; with sort=True chunks are stably ordered by chunk_index
        (so chunks gathered in any order give the canonical set)."""
        sets = list(sets)
        if not sets:
            return GraspSet.empty()
        merged = {n: np.concatenate([getattr(s, n) for s in sets]) for n in _FIELDS}
        if sort:
            order = np.argsort(merged["chunk_index"], kind="stable")
            merged = {n: a[order] for n, a in merged.items()}
        return GraspSet(**merged)

    @staticmethod
    def empty() -> GraspSet:
        """A set of no grasps."""
        z = np.zeros(0)
        return GraspSet(z, z, z, z, z, z, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=np.str_),
                        np.zeros(0, dtype=np.int64))


_FIELDS = tuple(GraspSet.__dataclass_fields__)


@dataclass(frozen=True)
class ChunkSpec:
    """One unit of work: `n` grasps on the object `object` (an ObjectSpec) at position (eta, omega) with
    (roll, spread) drawn uniformly from the given ranges. `id` is stable and file-name safe; `key` names
    the random stream. `e1`, `e2` and `extent` read the superquadric family's parameters."""

    protocol: str
    index: int
    shape_index: int
    position_index: int
    object: ObjectSpec
    eta: float
    omega: float
    n: int
    roll_range: tuple[float, float]
    spread_range: tuple[float, float]
    seed: int
    shared: bool = False

    def _sq(self, name: str) -> Any:
        if self.object.kind != "superquadric":
            raise TypeError(f"chunk {self.id} is on a {self.object.kind!r} object: it has no {name}")
        return self.object.param(name)

    @property
    def e1(self) -> float:
        """The superquadric's e1."""
        return float(self._sq("e1"))

    @property
    def e2(self) -> float:
        """The superquadric's e2."""
        return float(self._sq("e2"))

    @property
    def extent(self) -> float:
        """The superquadric's largest extent, mm (2 max axes in the axes form)."""
        ext = self._sq("extent")
        return float(ext) if ext is not None else 2.0 * max(self.object.param("axes"))

    @property
    def id(self) -> str:
        """`<protocol>-s<shape index>-p<position index>`, e.g. `paper-s03-p007`."""
        return f"{self.protocol}-s{self.shape_index:02d}-p{self.position_index:03d}"

    @property
    def key(self) -> str:
        """The string the chunk's random stream is derived from (with the seed): protocol name, the object
        (its family's stream_key: `e1=..|e2=..` for the paper's superquadrics) and position values, exactly
        (float repr), so a chunk's grasps do not depend on its index. In a protocol with shared grasps the
        object is left out: every shape draws the same (roll, spread) at a position."""
        obj = "shared" if self.shared else self.object.stream_key()
        return f"{self.protocol}|{obj}|eta={float(self.eta)!r}|omega={float(self.omega)!r}"

    def rng(self) -> np.random.Generator:
        """The chunk's own random Generator (fresh on every call)."""
        return stable_rng(self.seed, self.key)

    def sample(self) -> GraspSet:
        """Draw the chunk's grasps: roll first, then spread, `n` each, from the chunk's stream."""
        rng = self.rng()
        roll = rng.uniform(self.roll_range[0], self.roll_range[1], self.n)
        spread = rng.uniform(self.spread_range[0], self.spread_range[1], self.n)
        obj = self.object.build()
        point = obj.surface_point(self.eta, self.omega)
        normal = obj.normal(self.eta, self.omega)
        n = self.n
        return GraspSet(
            e1=np.full(n, float(self.e1)), e2=np.full(n, float(self.e2)),
            eta=np.full(n, float(self.eta)), omega=np.full(n, float(self.omega)),
            roll=roll, spread=spread,
            points=np.tile(point, (n, 1)), normals=np.tile(normal, (n, 1)),
            chunk_id=np.full(n, self.id), chunk_index=np.full(n, self.index, dtype=np.int64),
        )


def _range(name: str, value: Any, low: float | None, high: float | None) -> tuple[float, float]:
    arr = finite_array(name, value, shape=(2,))
    lo = real(f"{name}[0]", float(arr[0]), low=low, high=high)
    hi = real(f"{name}[1]", float(arr[1]), low=low, high=high)
    if hi < lo:
        raise ValueError(f"{name} = ({lo!r}, {hi!r}) is out of order: allowed {name}[0] <= {name}[1]")
    return lo, hi


def _shape(i: int, item: Any, extent: float) -> tuple[float, float] | ObjectSpec:
    """One protocol shape: an (e1, e2) pair, kept as a pair (also for a spec equal to the pair's), or an
    ObjectSpec of a family with surface parameters."""
    if isinstance(item, GraspObject):
        item = item.spec
    if isinstance(item, ObjectSpec):
        if not item.family.has_surface_parameters:
            raise TypeError(f"shapes[{i}] is a {item.kind!r} object: sampling positions (eta, omega) need a family "
                            "with surface parameters (superquadric)")
        p = dict(item.params)
        if (item.kind == "superquadric" and item.pose is None and p.get("a") == (1.0, 1.0, 1.0)
                and p.get("extent") == extent):
            return (float(p["e1"]), float(p["e2"]))
        item.build()  # validates the parameters now
        return item
    try:
        s = tuple(item)
    except TypeError:
        raise TypeError(f"shapes[{i}] must be an (e1, e2) pair, an ObjectSpec or a GraspObject, got {item!r}") from None
    if len(s) != 2:
        raise ValueError(f"shapes[{i}] must be an (e1, e2) pair, got {s!r}")
    return (real(f"shapes[{i}] e1", s[0], low=0.0, high=2.0, low_open=True),
            real(f"shapes[{i}] e2", s[1], low=0.0, high=2.0, low_open=True))


def _shapes(shapes: Any, extent: float) -> tuple[tuple[float, float] | ObjectSpec, ...]:
    if isinstance(shapes, (str, bytes)) or not hasattr(shapes, "__iter__"):
        raise TypeError(f"shapes must be a sequence of (e1, e2) pairs or ObjectSpecs, got {shapes!r}")
    out = [_shape(i, s, extent) for i, s in enumerate(shapes)]
    if not out:
        raise ValueError("shapes must hold at least one (e1, e2) pair, got none")
    if len(set(out)) != len(out):
        raise ValueError(f"shapes must be distinct, got {out!r}")
    return tuple(out)


def shape_spec(shape: tuple[float, float] | ObjectSpec, extent: float = 180.0) -> ObjectSpec:
    """The ObjectSpec of a protocol shape: an (e1, e2) pair is Superquadric(e1, e2, extent=extent)."""
    if isinstance(shape, ObjectSpec):
        return shape
    return ObjectSpec("superquadric", (("e1", float(shape[0])), ("e2", float(shape[1])), ("a", (1.0, 1.0, 1.0)),
                                       ("extent", float(extent))))


def shape_key(shape: tuple[float, float] | ObjectSpec) -> tuple[float, float]:
    """The (e1, e2) a protocol shape's rows carry (and summaries group by)."""
    if isinstance(shape, ObjectSpec):
        return (float(shape.param("e1")), float(shape.param("e2")))
    return (float(shape[0]), float(shape[1]))


@dataclass(frozen=True, eq=False)
class SamplingProtocol:
    """Grasps on every shape in `shapes` ((e1, e2) pairs: Superquadric(e1, e2, extent=extent); or ObjectSpecs
    or GraspObjects of a family with surface parameters, e.g. a posed superquadric) at every position of `positions` ((P, 2) array of (eta, omega),
    eta in [-pi/2, pi/2], omega in [-pi, pi]), `n_per_position` random (roll, spread) pairs at each, roll
    uniform in `roll_range` and spread uniform in `spread_range` (within [0, pi]; equal bounds fix it).
    `name` (letters, digits, '_' and '.') prefixes the chunk ids and keys the random streams. With
    `shared_grasps` every shape gets the same (roll, spread) draws at each position (common random numbers:
    shapes differ only by the shape, which is what a library interpolating across shapes needs)."""

    name: str
    shapes: tuple[tuple[float, float] | ObjectSpec, ...]
    positions: NDArray[np.float64]
    n_per_position: int
    roll_range: tuple[float, float] = (0.0, TWO_PI)
    spread_range: tuple[float, float] = (0.0, HALF_PI)
    seed: int = 0
    extent: float = 180.0
    shared_grasps: bool = False
    _chunks: tuple[ChunkSpec, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"name = {self.name!r} is not allowed: use letters, digits, '_' and '.'")
        object.__setattr__(self, "extent", real("extent", self.extent, low=0.0, low_open=True))
        object.__setattr__(self, "shapes", _shapes(self.shapes, self.extent))
        pos = finite_array("positions", self.positions, shape=(None, 2)).copy()
        if len(pos) == 0:
            raise ValueError("positions must hold at least one (eta, omega) pair, got none")
        for i, (eta, omega) in enumerate(pos):
            real(f"positions[{i}] eta", float(eta), low=-HALF_PI - 1e-12, high=HALF_PI + 1e-12)
            real(f"positions[{i}] omega", float(omega), low=-math.pi - 1e-12, high=math.pi + 1e-12)
        pairs = [(float(a), float(b)) for a, b in pos]
        if len(set(pairs)) != len(pairs):
            dup = next(p for i, p in enumerate(pairs) if p in pairs[:i])
            raise ValueError(f"positions must be distinct (eta, omega) pairs, got {dup!r} twice")
        pos.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "n_per_position", integer("n_per_position", self.n_per_position, low=1))
        object.__setattr__(self, "roll_range", _range("roll_range", self.roll_range, None, None))
        object.__setattr__(self, "spread_range", _range("spread_range", self.spread_range, 0.0, math.pi))
        object.__setattr__(self, "seed", integer("seed", self.seed, low=0))
        if not isinstance(self.shared_grasps, (bool, np.bool_)):
            raise TypeError(f"shared_grasps must be a bool, got {type(self.shared_grasps).__name__} {self.shared_grasps!r}")
        object.__setattr__(self, "shared_grasps", bool(self.shared_grasps))
        chunks = []
        for si, spec in enumerate(self.objects):
            for pi_, (eta, omega) in enumerate(pairs):
                chunks.append(ChunkSpec(self.name, len(chunks), si, pi_, spec, eta, omega, self.n_per_position,
                                        self.roll_range, self.spread_range, self.seed, self.shared_grasps))
        object.__setattr__(self, "_chunks", tuple(chunks))

    @property
    def objects(self) -> tuple[ObjectSpec, ...]:
        """Every shape as an ObjectSpec, in order."""
        return tuple(shape_spec(s, self.extent) for s in self.shapes)

    @property
    def n_positions(self) -> int:
        """Positions per shape."""
        return len(self.positions)

    @property
    def n_grasps(self) -> int:
        """Grasps in all: shapes x positions x n_per_position."""
        return len(self.shapes) * self.n_positions * self.n_per_position

    def chunks(self) -> list[ChunkSpec]:
        """The chunks in canonical order (shape-major, then position)."""
        return list(self._chunks)

    def chunk(self, chunk_id: str) -> ChunkSpec:
        """The chunk with this id."""
        for c in self._chunks:
            if c.id == chunk_id:
                return c
        raise ValueError(f"chunk_id = {chunk_id!r} is not a chunk of protocol {self.name!r} "
                         f"(ids run {self._chunks[0].id} .. {self._chunks[-1].id})")

    def sample(self, workers: int = 1) -> GraspSet:
        """Every chunk's grasps in canonical order; `workers` threads draw chunks concurrently, with the
        same result for any number of workers."""
        workers = integer("workers", workers, low=1)
        if workers == 1:
            parts = [c.sample() for c in self._chunks]
        else:
            with ThreadPoolExecutor(max_workers=workers) as pool:
                parts = list(pool.map(ChunkSpec.sample, self._chunks))
        return GraspSet.concat(parts, sort=True)

    def with_seed(self, seed: int) -> SamplingProtocol:
        """The same protocol with another seed."""
        return SamplingProtocol(self.name, self.shapes, self.positions, self.n_per_position, self.roll_range,
                                self.spread_range, seed, self.extent, self.shared_grasps)


def grid_positions(etas: Sequence[float], omegas: Sequence[float], merge_poles: bool = True) -> NDArray[np.float64]:
    """(eta, omega) for every eta x omega (eta-major). With merge_poles, positions at eta = +-pi/2 (where
    omega does not move the point) are kept once, with the first omega."""
    e = finite_array("etas", etas, ndim=1)
    w = finite_array("omegas", omegas, ndim=1)
    if len(e) == 0 or len(w) == 0:
        raise ValueError(f"etas and omegas must be non-empty, got {len(e)} and {len(w)} values")
    out = []
    for eta in e.tolist():
        pole = abs(abs(eta) - HALF_PI) < 1e-12
        for omega in (w[:1] if pole and merge_poles else w).tolist():
            out.append((eta, omega))
    return np.array(out, dtype=np.float64)


def paper_positions() -> NDArray[np.float64]:
    """The paper's 16 start positions on 1/8 of the surface: eta in {0, pi/10, 2pi/10, 3pi/10, 4pi/10} x
    omega in {0, pi/4, pi/2}, then the pole (pi/2, 0) once."""
    return grid_positions([k * math.pi / 10 for k in range(6)], [0.0, math.pi / 4, HALF_PI], merge_poles=True)


def fig3_positions(keep_pole_duplicates: bool = True) -> NDArray[np.float64]:
    """Fig. 3's 16 x 9 grid: eta = j (pi/2)/8, j = 0..8 (major) x omega = k 2pi/16, k = 0..15, wrapped into
    (-pi, pi]. The 16 positions of j = 8 all lie on the pole; keep_pole_duplicates=False keeps one."""
    omegas = [math.remainder(k * TWO_PI / 16, TWO_PI) if k * 2 > 16 else k * TWO_PI / 16 for k in range(16)]
    return grid_positions([j * HALF_PI / 8 for j in range(9)], omegas, merge_poles=not keep_pole_duplicates)


def fibonacci_positions(n: int) -> NDArray[np.float64]:
    """n positions evenly spread over the whole sphere of directions (a Fibonacci lattice): (eta, omega)
    with sin(eta) = 1 - (2i + 1)/n and omega = i x the golden angle, wrapped into (-pi, pi]. On the sphere
    they are area-uniform; on other shapes they are even in (sin eta, omega)."""
    n = integer("n", n, low=1)
    i = np.arange(n, dtype=np.float64)
    eta = np.arcsin(1.0 - (2.0 * i + 1.0) / n)
    golden = math.pi * (3.0 - math.sqrt(5.0))
    omega = np.remainder(i * golden + math.pi, TWO_PI) - math.pi
    return np.column_stack([eta, omega])


def random_positions(n: int, seed: int = 0, octant: bool = False) -> NDArray[np.float64]:
    """n random positions, uniform in (sin eta, omega) (area-uniform on the sphere), over the whole surface
    or, with octant=True, over eta, omega in [0, pi/2]; drawn from a stream keyed by (seed, n, octant)."""
    n = integer("n", n, low=1)
    rng = stable_rng(seed, f"random_positions|n={n}|octant={bool(octant)}")
    if octant:
        return np.column_stack([np.arcsin(rng.uniform(0.0, 1.0, n)), rng.uniform(0.0, HALF_PI, n)])
    return np.column_stack([np.arcsin(rng.uniform(-1.0, 1.0, n)), rng.uniform(-math.pi, math.pi, n)])


def grid_protocol(shapes: Sequence[tuple[float, float]], etas: Sequence[float], omegas: Sequence[float],
                  n_per_position: int, *, roll_range: tuple[float, float] = (0.0, TWO_PI),
                  spread_range: tuple[float, float] = (0.0, HALF_PI), seed: int = 0, name: str = "grid",
                  merge_poles: bool = True, extent: float = 180.0) -> SamplingProtocol:
    """A protocol on the eta x omega grid (see grid_positions) of every shape."""
    return SamplingProtocol(name, tuple(shapes), grid_positions(etas, omegas, merge_poles), n_per_position,
                            roll_range, spread_range, seed, extent)


def paper_protocol(shapes: Sequence[tuple[float, float]] | None = None, seed: int = 0, n_per_position: int = 100,
                   extent: float = 180.0) -> SamplingProtocol:
    """The paper's training data (§III.C, §V): 16 positions x 100 random (roll in [0, 2pi), spread in
    [0, pi/2]) on each shape (default: the nine of paper_training_set()), 14,400 grasps."""
    return SamplingProtocol("paper", tuple(paper_training_set() if shapes is None else shapes), paper_positions(),
                            n_per_position, (0.0, TWO_PI), (0.0, HALF_PI), seed, extent)


def shape_grid(n: int = 10, low: float = 0.1, high: float = 2.0) -> list[tuple[float, float]]:
    """n x n shapes (e1, e2), each exponent on n even steps from `low` to `high` (rounded to 3 decimals),
    e1-major: the shape coverage a grasp library (learner "nearest_shape") needs."""
    n = integer("n", n, low=1, high=100)
    low = real("low", low, low=0.0, high=2.0, low_open=True)
    high = real("high", high, low=low, high=2.0)
    if n > 1 and high == low:
        raise ValueError(f"high = {high} equals low: allowed high > low for n = {n} > 1")
    axis = [round(float(v), 3) for v in np.linspace(low, high, n)]
    if len(set(axis)) != n:
        raise ValueError(f"n = {n} steps from {low} to {high} do not stay distinct at 3 decimals: allowed fewer steps")
    return [(a, b) for a in axis for b in axis]


def shape_grid_protocol(n: int = 10, seed: int = 0, n_per_position: int = 25, low: float = 0.1, high: float = 2.0,
                        extent: float = 180.0) -> SamplingProtocol:
    """A grasp library's data: the paper's 16 positions x `n_per_position` random (roll, spread) on each
    of the n x n shapes of shape_grid(n, low, high), the same draws on every shape (shared_grasps). The
    default, 100 shapes x 400 grasps = 40,000 simulations (under a minute on two cores), is what planning
    without search on unseen shapes needs (measured in benchmarks/bench_learners.py)."""
    return SamplingProtocol("shape_grid", tuple(shape_grid(n, low, high)), paper_positions(), n_per_position,
                            (0.0, TWO_PI), (0.0, HALF_PI), seed, extent, True)


def fig3_protocol(shapes: Sequence[tuple[float, float]] = ((1.0, 1.0), (1.0, 0.2)), seed: int = 0,
                  n_per_position: int = 25, keep_pole_duplicates: bool = True,
                  extent: float = 180.0) -> SamplingProtocol:
    """Fig. 3's data: the 16 x 9 grid of fig3_positions with 25 random (roll, spread) each, 3,600 grasps
    a shape (the sphere and the rounded diamond by default)."""
    return SamplingProtocol("fig3", tuple(shapes), fig3_positions(keep_pole_duplicates), n_per_position,
                            (0.0, TWO_PI), (0.0, HALF_PI), seed, extent)


def noise_protocol(seed: int = 0, n_positions: int = 160, spread: float = math.pi / 3,
                   shape: tuple[float, float] = (1.0, 1.0), extent: float = 180.0) -> SamplingProtocol:
    """The simulator-noise test of §V (Fig. 7): one grasp at each of `n_positions` Fibonacci-lattice
    positions on the sphere, spread fixed (60 degrees), roll random in [0, 2pi)."""
    spread = real("spread", spread, low=0.0, high=math.pi)
    return SamplingProtocol("noise", (tuple(shape),), fibonacci_positions(n_positions), 1, (0.0, TWO_PI),
                            (spread, spread), seed, extent)
