"""Dataset generation: test every grasp of a sampling protocol with the C++ grasp tester, on a local
process pool, any concurrent.futures executor or a dask.distributed cluster, into a resumable dataset
folder (see sqgrasp.dataset for the layout and the columns).

    import sqgrasp
    from sqgrasp.sampling import paper_protocol
    summary = sqgrasp.generate(paper_protocol(seed=0), "data/paper")     # or sqgrasp.generate("paper", ...)
    table = sqgrasp.load_dataset("data/paper")

This module is callable: `sqgrasp.generate(...)` is `sqgrasp.generate.generate(...)`.

Work is split into the protocol's chunks (one shape x one start position). Each chunk is one batch call into
the tester (`GraspTester.test_many`, single-threaded inside a worker); each worker process keeps a cache of
testers keyed by shape and tester configuration, so it builds each shape's tester once. Workers return the
chunk's rows already encoded as its Parquet file, with the counts the run's summary needs; only the calling
process writes files (so a cluster needs no shared file system), each chunk
atomically with a checksummed sidecar, so a run killed at any moment and started again (same arguments,
same folder) skips the finished chunks and ends with exactly the rows of an uninterrupted run. Rows depend
only on the configuration and the seed, not on the number of workers or the order chunks finish in (the
time_* columns excepted: they are measured).

A grasp the core fails on is recorded with its status (invalid_input when the core raised for it) and never
stops the run. A chunk whose worker raises is retried (`retries`, default once), then reported: the run
ends with a GenerationError listing the failed chunks, the finished ones kept.

The manifest (manifest.json) records the configuration: the protocol (name, shapes, positions,
n_per_position, roll and spread ranges, extent), the seed, the mesh resolution, the hand file's name and
SHA-256 (with its DOF and link names), the object material, the contact threshold, every tester option,
the package version and the feature layout, plus the chunk ids in canonical order. An existing folder with
a different configuration is refused, naming the fields that differ.
"""

from __future__ import annotations

import concurrent.futures as cf
import datetime as _dt
import inspect
import json
import math
import multiprocessing
import os
import platform
import socket
import sys
import threading
import time
import types
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import dataset as _ds
from ._validate import integer, real
from .sampling import ChunkSpec, GraspSet, SamplingProtocol, fig3_protocol, noise_protocol, paper_protocol

__all__ = ["PROTOCOLS", "ChunkOutput", "GenerateSummary", "GenerationError", "TesterConfig", "build_manifest",
           "generate", "make_protocol", "run_chunk", "tester_config"]

PROTOCOLS: tuple[str, ...] = ("paper", "fig3", "noise")
"""Names accepted by make_protocol, `generate(protocol=...)` and `sqgrasp generate --protocol`."""

_OWN_OPTIONS = ("object_material", "contact_threshold")
_NOT_OPTIONS = ("self", "hand", "mesh") + _OWN_OPTIONS
_DEFAULT_OPTIONS = {"compute_volume": True}


# --------------------------------------------------------------------------------------- protocols

def make_protocol(name: str, *, seed: int = 0, shapes: Sequence[tuple[float, float]] | None = None,
                  n_per_position: int | None = None) -> SamplingProtocol:
    """A named protocol of sqgrasp.sampling ('paper', 'fig3' or 'noise') with `seed`, optionally on other
    `shapes` ((e1, e2) pairs; 'noise' takes one) or with another `n_per_position` (not for 'noise', which
    tests one grasp at each of its positions)."""
    if not isinstance(name, str):
        raise TypeError(f"protocol must be a protocol name (str) or a SamplingProtocol, got {type(name).__name__}")
    if name not in PROTOCOLS:
        raise ValueError(f"protocol = {name!r} is not a protocol: allowed {', '.join(PROTOCOLS)} (or a SamplingProtocol)")
    seed = integer("seed", seed, low=0)
    if name == "noise":
        if n_per_position is not None and integer("n_per_position", n_per_position, low=1) != 1:
            raise ValueError(f"n_per_position = {n_per_position} is not allowed for the noise protocol: allowed 1 "
                             "(one grasp at each of its 160 positions)")
        if shapes is None:
            return noise_protocol(seed=seed)
        shapes = list(shapes)
        if len(shapes) != 1:
            raise ValueError(f"the noise protocol takes exactly one shape, got {len(shapes)}")
        if len(tuple(shapes[0])) != 2:
            raise ValueError(f"shapes[0] must be an (e1, e2) pair, got {shapes[0]!r}")
        e1 = real("shapes[0] e1", tuple(shapes[0])[0], low=0.0, high=2.0, low_open=True)
        e2 = real("shapes[0] e2", tuple(shapes[0])[1], low=0.0, high=2.0, low_open=True)
        return noise_protocol(seed=seed, shape=(e1, e2))
    kwargs: dict[str, Any] = {"seed": seed}
    if shapes is not None:
        kwargs["shapes"] = shapes
    if n_per_position is not None:
        kwargs["n_per_position"] = n_per_position
    return (paper_protocol if name == "paper" else fig3_protocol)(**kwargs)


def _as_protocol(protocol: Any, seed: int | None) -> SamplingProtocol:
    if isinstance(protocol, SamplingProtocol):
        return protocol if seed is None else protocol.with_seed(seed)
    if isinstance(protocol, str):
        return make_protocol(protocol, seed=0 if seed is None else seed)
    raise TypeError(f"protocol must be a protocol name ({', '.join(PROTOCOLS)}) or a sqgrasp.sampling.SamplingProtocol, "
                    f"got {type(protocol).__name__}")


# ------------------------------------------------------------------------------------ tester config

@dataclass(frozen=True)
class TesterConfig:
    """How every chunk's grasps are tested (picklable; shared by all chunks of a run).

    `hand` is 'barrett' (the shipped hand file, looked up on each worker) or a hand file path; with
    `hand_sha256` set a worker refuses a hand file with other content. `options` are further GraspTester
    keywords as sorted (name, value) pairs. Build one with `tester_config`, which validates and fills in
    the tester's defaults."""

    resolution: int = 25
    hand: str = "barrett"
    hand_sha256: str | None = None
    object_material: str = "metal"
    contact_threshold: float = 0.2
    options: tuple[tuple[str, Any], ...] = tuple(sorted(_DEFAULT_OPTIONS.items()))

    def tester_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of GraspTester (besides the hand and the mesh)."""
        return {"object_material": self.object_material, "contact_threshold": self.contact_threshold,
                **dict(self.options)}


def _tester_option_defaults() -> dict[str, Any]:
    from .tester import GraspTester

    sig = inspect.signature(GraspTester.__init__)
    return {n: p.default for n, p in sig.parameters.items()
            if n not in _NOT_OPTIONS and p.default is not inspect.Parameter.empty
            and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}


def tester_config(*, resolution: int = 25, hand: str | os.PathLike[str] = "barrett", object_material: str = "metal",
                  contact_threshold: float = 0.2, tester_options: dict[str, Any] | None = None) -> TesterConfig:
    """A validated TesterConfig: the mesh `resolution` (the paper: 25), the hand ('barrett' or a hand file),
    the object material, the contact threshold (mm) and further GraspTester options (default
    compute_volume=True; every other option at the tester's default, recorded explicitly). The hand file's
    SHA-256 is filled in. Building a tester for real is left to the first chunk (see `generate`)."""
    resolution = integer("resolution", resolution, low=4, high=4096)
    if isinstance(hand, os.PathLike):
        hand = os.fspath(hand)
    if not isinstance(hand, str):
        raise TypeError(f"hand must be 'barrett' or a hand file path, got {type(hand).__name__} {hand!r}")
    if hand != "barrett":
        p = Path(hand)
        if not p.is_file():
            raise ValueError(f"hand = {hand!r} is neither 'barrett' nor an existing hand file")
        hand = str(p.resolve())
    if not isinstance(object_material, str):
        raise TypeError(f"object_material must be a material name (str), got {type(object_material).__name__}")
    from .tester import MATERIALS

    if object_material not in MATERIALS:
        raise ValueError(f"object_material = {object_material!r} is not a material: allowed {', '.join(MATERIALS)}")
    contact_threshold = real("contact_threshold", contact_threshold, low=0.0, low_open=True, high=100.0)
    defaults = _tester_option_defaults()
    opts = dict(defaults)
    opts.update(_DEFAULT_OPTIONS)
    if tester_options is not None:
        if not isinstance(tester_options, dict):
            raise TypeError(f"tester_options must be a dict of GraspTester keywords, got {type(tester_options).__name__}")
        for k, v in tester_options.items():
            if k in _OWN_OPTIONS:
                raise ValueError(f"tester_options[{k!r}]: pass {k} as its own argument")
            if k not in defaults:
                raise ValueError(f"tester_options[{k!r}] is not a GraspTester option: allowed {', '.join(sorted(defaults))}")
            opts[k] = v
    for k, v in opts.items():
        if not isinstance(v, (bool, int, float, str, type(None))) or (isinstance(v, float) and not math.isfinite(v)):
            raise TypeError(f"tester_options[{k!r}] must be a finite number, a bool, a str or None, got {v!r}")
    sha = _ds.file_sha256(_hand_file(hand))
    return TesterConfig(resolution, hand, sha, object_material, contact_threshold, tuple(sorted(opts.items())))


def _hand_file(spec: str) -> str:
    if spec == "barrett":
        from .hand import hands_dir

        return str(hands_dir() / "barrett.json")
    return spec


# ------------------------------------------------------------------------------------- the workers

_LOCK = threading.Lock()
_HANDS: dict[tuple[str, str | None], Any] = {}
_TESTERS: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_MAX_TESTERS = 64


def _load_hand(config: TesterConfig) -> Any:
    key = (config.hand, config.hand_sha256)
    with _LOCK:
        hand = _HANDS.get(key)
        if hand is not None:
            return hand
        from .hand import barrett_hand, load_hand

        hand = barrett_hand() if config.hand == "barrett" else load_hand(config.hand)
        if config.hand_sha256 is not None:
            source = getattr(hand, "source", None) or _hand_file(config.hand)
            sha = _ds.file_sha256(source)
            if sha != config.hand_sha256:
                raise RuntimeError(f"the hand file {source} on {socket.gethostname()} has SHA-256 {sha[:16]}..., the "
                                   f"run was configured with {config.hand_sha256[:16]}...: install the same sqgrasp "
                                   "(or hand file) on every worker")
        _HANDS[key] = hand
        return hand


def _tester(chunk: ChunkSpec, config: TesterConfig) -> Any:
    key = (float(chunk.e1), float(chunk.e2), float(chunk.extent), config)
    with _LOCK:
        t = _TESTERS.get(key)
        if t is not None:
            _TESTERS.move_to_end(key)
            return t
    hand = _load_hand(config)
    from .shapes import Superquadric
    from .tester import GraspTester

    mesh = Superquadric(chunk.e1, chunk.e2, extent=chunk.extent).mesh(config.resolution)
    t = GraspTester(hand, mesh, **config.tester_kwargs())
    with _LOCK:
        t = _TESTERS.setdefault(key, t)
        _TESTERS.move_to_end(key)
        while len(_TESTERS) > _MAX_TESTERS:
            _TESTERS.popitem(last=False)
    return t


def _clear_caches() -> None:
    """Forget the cached hands and testers of this process (for tests)."""
    with _LOCK:
        _HANDS.clear()
        _TESTERS.clear()


def _status_code(name: str) -> int:
    from .tester import STATUS_NAMES

    return STATUS_NAMES.index(name)


def _test_batch(tester: Any, grasps: GraspSet) -> tuple[Any, int]:
    """One test_many call (single-threaded: deterministic); if the core raises for the batch, each grasp
    alone, recording the ones it raises for as invalid_input. Returns the result and that count."""
    try:
        return tester.test_many(grasps.points, grasps.normals, grasps.roll, grasps.spread, threads=1), 0
    except Exception as batch_error:  # noqa: BLE001 - isolated below, re-raised when every grasp fails
        n = len(grasps)
        hand = tester.hand
        d, j = int(hand.num_dofs), int(hand.num_joints)
        out = types.SimpleNamespace(
            status=np.full(n, _status_code("invalid_input"), dtype=np.int32), quality=np.zeros(n),
            volume=np.zeros(n), num_contacts=np.zeros(n, dtype=np.int32),
            bodies_in_contact=np.zeros(n, dtype=np.uint64), dofs=np.full((n, d), np.nan),
            joints=np.full((n, j), np.nan), breakaway=np.zeros((n, j), dtype=bool),
            palm_pose=np.full((n, 4, 4), np.nan), approach_distance=np.full(n, np.nan),
            min_gap=np.full(n, np.nan), times=np.zeros((n, len(_ds.STAGES))))
        errors = 0
        for i in range(n):
            s = slice(i, i + 1)
            try:
                r = tester.test_many(grasps.points[s], grasps.normals[s], grasps.roll[s], grasps.spread[s], threads=1)
            except Exception:  # noqa: BLE001 - recorded as the grasp's status
                errors += 1
                continue
            for name in vars(out):
                getattr(out, name)[s] = np.asarray(getattr(r, name)).reshape(getattr(out, name)[s].shape)
        if errors == n:
            raise batch_error
        return out, errors


@dataclass(frozen=True)
class ChunkOutput:
    """What a worker sends back for one chunk: its rows, already encoded as the chunk's Parquet file
    (the collecting process only writes the bytes: encoding 144 chunks there, and unpickling their
    tables, was ~0.5 s of CPU taken from the workers on a 2-core machine), the counts the run's summary
    needs, and how it went."""

    chunk_id: str
    parquet: bytes
    rows: int
    tally: Any
    seconds: float
    host: str
    pid: int
    core_errors: int = 0

    @property
    def table(self) -> Any:
        """The rows as a pyarrow.Table (decoded from the Parquet bytes)."""
        return _ds.pq.read_table(_ds.pa.BufferReader(self.parquet))


def _chunk_table(chunk: ChunkSpec, config: TesterConfig) -> tuple[Any, int]:
    from .tester import STATUS_NAMES

    grasps = chunk.sample()
    tester = _tester(chunk, config)
    result, errors = _test_batch(tester, grasps)
    table = _ds.rows_table(grasps, result, link_names=list(tester.hand.link_names),
                           dof_names=list(tester.hand.dof_names), status_names=STATUS_NAMES)
    return table, errors


def run_chunk(chunk: ChunkSpec, config: TesterConfig | None = None) -> Any:
    """Test one chunk's grasps (one batch call, single-threaded) and return its rows as a pyarrow.Table
    (the columns of sqgrasp.dataset). `config` defaults to `tester_config()` (the paper's set-up)."""
    if not isinstance(chunk, ChunkSpec):
        raise TypeError(f"chunk must be a sqgrasp.sampling.ChunkSpec, got {type(chunk).__name__}")
    if config is None:
        config = tester_config()
    elif not isinstance(config, TesterConfig):
        raise TypeError(f"config must be a TesterConfig (see tester_config), got {type(config).__name__}")
    return _chunk_table(chunk, config)[0]


def _task(chunk: ChunkSpec, config: TesterConfig) -> ChunkOutput:
    """The unit of work sent to executors (module level, so spawn-started workers can import it)."""
    t0 = time.perf_counter()
    table, errors = _chunk_table(chunk, config)
    tally = _Tally()
    tally.add(table)
    return ChunkOutput(chunk.id, _ds.encode_chunk(table), table.num_rows, tally, time.perf_counter() - t0,
                       socket.gethostname(), os.getpid(), errors)


# ------------------------------------------------------------------------------------- executors

def _default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _watch_parent(parent: int) -> None:
    """Pool worker initializer: exit when the parent is gone (killed with -9, say), instead of waiting on
    the pool's queues forever."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="sqgrasp-parent-watch", daemon=True).start()


class _InlineRunner:
    """workers=0: every chunk in this process, one after the other."""

    window = 1
    description = "this process"

    def submit(self, chunk: ChunkSpec, config: TesterConfig) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            fut.set_result(_task(chunk, config))
        except Exception as exc:  # noqa: BLE001 - handed to the retry logic like a worker's
            fut.set_exception(exc)
        return fut

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        return set(futures)

    def close(self, cancel: bool) -> None:
        pass


# A spawned worker re-runs the parent's main script to rebuild its module; a script that calls generate()
# without the `if __name__ == "__main__":` guard would start a pool in every worker. The worker notices
# (multiprocessing marks the process while it imports the main module), leaves a note in the file the
# parent named in this environment variable, and exits; the parent then stops with one line.
_UNGUARDED_ENV = "SQGRASP_UNGUARDED_MAIN_NOTE"
UNGUARDED_MAIN_MESSAGE = ("the script that calls sqgrasp.generate has no `if __name__ == \"__main__\":` guard: worker "
                          "processes are spawned and re-run the script, so put the call under that guard")


def _refuse_in_spawned_main() -> None:
    """Called first by generate(): inside a worker that is still importing the parent's main script."""
    if not getattr(multiprocessing.current_process(), "_inheriting", False):
        return
    note = os.environ.get(_UNGUARDED_ENV)
    if note:
        try:
            Path(note).write_text("unguarded\n")
        except OSError:
            pass
    raise SystemExit(3)


def _warm_up() -> None:
    """A no-op task: unpickling it imports this module (numpy, pyarrow, the core) in a fresh worker."""


class _PoolRunner:
    """Our own process pool (spawn-started); rebuilt if a worker dies."""

    def __init__(self, workers: int) -> None:
        import tempfile

        self.workers = workers
        self.window = 4 * workers
        self.description = f"local process pool ({workers} worker{'s' if workers != 1 else ''})"
        fd, self.note = tempfile.mkstemp(prefix="sqgrasp-spawn-")
        os.close(fd)
        os.unlink(self.note)  # a worker creates it only if it finds the main script unguarded
        self._saved_env = os.environ.get(_UNGUARDED_ENV)
        os.environ[_UNGUARDED_ENV] = self.note  # inherited by every worker this pool spawns
        self.pool = self._new()
        # The pool spawns one process per submit until it is full: starting them now lets their imports
        # (~0.5 s) overlap the caller's set-up instead of delaying the first chunk.
        for _ in range(workers):
            self.pool.submit(_warm_up)

    def _new(self) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_watch_parent, initargs=(os.getpid(),))

    def unguarded_main(self) -> bool:
        """True when a worker found the caller's main script calling generate() without the guard."""
        return os.path.exists(self.note)

    def submit(self, chunk: ChunkSpec, config: TesterConfig) -> cf.Future:
        try:
            return self.pool.submit(_task, chunk, config)
        except cf.process.BrokenProcessPool:  # a worker died (e.g. killed): start a fresh pool
            if self.unguarded_main():
                raise GenerationError(UNGUARDED_MAIN_MESSAGE, {}, Path()) from None
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new()
            return self.pool.submit(_task, chunk, config)

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        return cf.wait(list(futures), return_when=cf.FIRST_COMPLETED).done

    def close(self, cancel: bool) -> None:
        try:
            self.pool.shutdown(wait=True, cancel_futures=cancel)
        finally:
            if self._saved_env is None:
                os.environ.pop(_UNGUARDED_ENV, None)
            else:
                os.environ[_UNGUARDED_ENV] = self._saved_env
            if os.path.exists(self.note):
                os.unlink(self.note)


class _ExecutorRunner:
    """A concurrent.futures.Executor the caller owns (not shut down here)."""

    def __init__(self, executor: cf.Executor) -> None:
        self.executor = executor
        self.window = 4 * int(getattr(executor, "_max_workers", 0) or 16)
        self.description = type(executor).__name__
        self.pending: set[cf.Future] = set()

    def submit(self, chunk: ChunkSpec, config: TesterConfig) -> cf.Future:
        fut = self.executor.submit(_task, chunk, config)
        self.pending.add(fut)
        return fut

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        done = cf.wait(list(futures), return_when=cf.FIRST_COMPLETED).done
        self.pending -= done
        return done

    def close(self, cancel: bool) -> None:
        if cancel:
            for f in self.pending:
                f.cancel()


class _DaskRunner:
    """A dask.distributed cluster, through a Client (ours, closed at the end, or the caller's)."""

    def __init__(self, client: Any, owned: bool, run_key: str) -> None:
        import distributed

        self.distributed = distributed
        self.client = client
        self.owned = owned
        self.run_key = run_key
        self.attempt = 0
        self.pending: set[Any] = set()
        self.done: Any = None  # an as_completed over our futures (distributed.wait wants a default client)
        try:
            nthreads = sum(client.nthreads().values())
        except Exception:  # noqa: BLE001 - only used to size the window
            nthreads = 0
        self.window = max(64, 4 * nthreads)
        self.description = f"dask cluster at {client.scheduler.address} ({len(client.nthreads())} workers)"

    def submit(self, chunk: ChunkSpec, config: TesterConfig) -> Any:
        self.attempt += 1
        fut = self.client.submit(_task, chunk, config, key=f"sqgrasp-{self.run_key}-{chunk.id}-{self.attempt}",
                                 pure=False, retries=0)
        self.pending.add(fut)
        if self.done is None:
            self.done = self.distributed.as_completed([fut], loop=self.client.loop)
        else:
            self.done.add(fut)
        return fut

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        done = {next(self.done), *self.done.next_batch(block=False)}
        self.pending -= done
        return done

    def close(self, cancel: bool) -> None:
        try:
            if cancel and self.pending:
                self.client.cancel(list(self.pending))
        finally:
            self.pending.clear()
            if self.owned:
                self.client.close()


def _dask_client(scheduler: Any, timeout: float | None = None) -> tuple[Any, bool]:
    try:
        import distributed
    except ImportError:
        raise ImportError("scheduler= needs dask.distributed: pip install 'sqgrasp[dist]'") from None
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    address = scheduler
    if not isinstance(scheduler, str):
        address = getattr(scheduler, "scheduler_address", None)  # a LocalCluster or similar
        if not isinstance(address, str):
            raise TypeError("scheduler must be an address such as 'tcp://HOST:PORT', a dask.distributed.Client or a "
                            f"cluster object, got {type(scheduler).__name__}")
    if "://" not in address and ":" not in address:
        raise ValueError(f"scheduler = {address!r} is not a scheduler address: allowed 'tcp://HOST:PORT' or 'HOST:PORT'")
    kw = {} if timeout is None else {"timeout": timeout}  # None: dask's config (distributed.comm.timeouts.connect)
    try:
        return distributed.Client(address, set_as_default=False, **kw), True
    except (OSError, TimeoutError) as exc:
        waited = "" if timeout is None else f" within {timeout:g} s"
        raise ConnectionError(f"could not connect to the dask scheduler at {address}{waited}: {exc}") from None


def _make_runner(workers: int | None, executor: Any, scheduler: Any, run_key: str,
                 connect_timeout: float | None = None) -> Any:
    if scheduler is not None:
        client, owned = _dask_client(scheduler, connect_timeout)
        return _DaskRunner(client, owned, run_key)
    if executor is not None:
        try:
            import distributed

            if isinstance(executor, distributed.Client):
                return _DaskRunner(executor, False, run_key)
        except ImportError:
            pass
        return _ExecutorRunner(executor)
    n = _default_workers() if workers is None else workers
    return _InlineRunner() if n == 0 else _PoolRunner(n)


# ---------------------------------------------------------------------------------- the dataset folder

def build_manifest(protocol: SamplingProtocol, config: TesterConfig) -> dict[str, Any]:
    """The manifest of a dataset of `protocol` tested with `config` (loads the hand to record its names)."""
    from . import __version__
    from .features import FEATURE_LAYOUT, FEATURE_NAMES
    from .tester import STATUS_NAMES

    hand = _load_hand(config)
    cfg = {
        "protocol": {
            "name": protocol.name,
            "shapes": [list(s) for s in protocol.shapes],
            "positions": protocol.positions.tolist(),
            "n_per_position": protocol.n_per_position,
            "roll_range": list(protocol.roll_range),
            "spread_range": list(protocol.spread_range),
            "extent": protocol.extent,
        },
        "seed": protocol.seed,
        "mesh": {"kind": "superquadric", "resolution": config.resolution},
        "hand": {"file": os.path.basename(_hand_file(config.hand)), "sha256": config.hand_sha256,
                 "name": str(getattr(hand, "name", "")), "dof_names": list(hand.dof_names),
                 "link_names": list(hand.link_names)},
        "object_material": config.object_material,
        "contact_threshold": config.contact_threshold,
        "tester_options": dict(config.options),
        "sqgrasp_version": __version__,
        "feature_layout": FEATURE_LAYOUT,
        "feature_names": list(FEATURE_NAMES),
        "status_names": list(STATUS_NAMES),
    }
    cfg = json.loads(json.dumps(cfg, allow_nan=False))  # tuples -> lists, exactly as read back
    chunks = protocol.chunks()
    return {
        "format": _ds.FORMAT,
        "config": cfg,
        "config_sha256": _ds.digest(cfg),
        "n_chunks": len(chunks),
        "rows_per_chunk": protocol.n_per_position,
        "n_grasps": protocol.n_grasps,
        "chunks": [c.id for c in chunks],
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "environment": {"python": platform.python_version(), "numpy": np.__version__,
                        "pyarrow": _ds.pa.__version__, "platform": platform.platform()},
    }


class _FolderLock:
    """An exclusive lock on a dataset folder (fcntl.flock on <out>/.lock, released by the OS if the process
    dies), so two runs never write the same folder at once."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.fd: int | None = None

    def __enter__(self) -> _FolderLock:
        path = self.root / ".lock"
        try:
            self.fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ValueError(f"out = {str(self.root)!r} is not writable: {exc.strerror or exc}") from None
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            return self
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self.fd)
            self.fd = None
            raise ValueError(f"out = {str(self.root)!r} is being written by another sqgrasp generate run (it holds "
                             f"{path}); wait for it to end or stop it") from None
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.fd is not None:
            os.close(self.fd)  # releases the flock
            self.fd = None


def _check_folder(out: Any) -> Path:
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"out must be a folder path (str or os.PathLike), got {type(out).__name__}")
    root = Path(out).expanduser()
    if root.exists() and not root.is_dir():
        raise ValueError(f"out = {str(root)!r} is not writable: it is a file, not a folder")
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out = {str(root)!r} is not writable: {exc.strerror or exc}") from None
    if not os.access(root, os.W_OK | os.X_OK):
        raise ValueError(f"out = {str(root)!r} is not writable: permission denied")
    if not (root / _ds.MANIFEST).exists():
        foreign = sorted(p.name for p in root.iterdir() if p.name not in (".lock", _ds.CHUNK_DIR))
        if foreign:
            raise ValueError(f"out = {str(root)!r} is not empty and holds no sqgrasp dataset ({', '.join(foreign[:3])}"
                             f"{', ...' if len(foreign) > 3 else ''}): choose an empty or new folder")
    return root


def _open_dataset(root: Path, manifest: dict[str, Any]) -> None:
    """Under the folder's lock: adopt the existing manifest if it matches, or write the new one."""
    path = root / _ds.MANIFEST
    if path.exists():
        existing = _ds.read_manifest(root)
        diffs = _ds.config_differences(existing["config"], manifest["config"])
        if not diffs and existing["chunks"] != manifest["chunks"]:
            diffs = ["chunks: the chunk ids differ"]
        if diffs:
            listed = "\n  ".join(diffs[:12]) + ("\n  ..." if len(diffs) > 12 else "")
            fields = ", ".join(d.split(":", 1)[0] for d in diffs[:12])
            raise ValueError(f"out = {str(root)!r} holds a dataset with a different configuration ({fields}); refusing "
                             f"to mix datasets:\n  {listed}\nuse another output folder, or delete this one to start "
                             "over")
    else:
        _ds.write_atomic(path, _ds._json_bytes(manifest))
    (root / _ds.CHUNK_DIR).mkdir(exist_ok=True)
    _ds.remove_stray_temporaries(root)


# ---------------------------------------------------------------------------------------- the run

class GenerationError(RuntimeError):
    """Some chunks failed in every attempt. `failed` maps chunk id -> the last error; `out` is the
    folder (finished chunks are kept there; rerunning the same command retries only the rest)."""

    def __init__(self, message: str, failed: dict[str, str], out: Path) -> None:
        super().__init__(message)
        self.failed = failed
        self.out = out


@dataclass(frozen=True)
class GenerateSummary:
    """How a `generate` run went, and the dataset it left (all of it, earlier runs' chunks included)."""

    out: Path
    protocol: str
    n_grasps: int
    n_chunks: int
    chunks_run: int
    chunks_skipped: int
    grasps_run: int
    wall_time: float
    executor: str
    zero_quality: int
    mean_quality: dict[tuple[float, float], float] = field(default_factory=dict)
    std_quality: dict[tuple[float, float], float] = field(default_factory=dict)
    status_counts: dict[str, int] = field(default_factory=dict)
    core_errors: int = 0
    worker_seconds: float = 0.0

    @property
    def zero_quality_share(self) -> float:
        """Share of the dataset's grasps with zero quality."""
        return self.zero_quality / self.n_grasps if self.n_grasps else 0.0

    @property
    def grasps_per_second(self) -> float:
        """Grasps tested in this run per second of wall time."""
        return self.grasps_run / self.wall_time if self.wall_time > 0 else 0.0

    def __str__(self) -> str:
        lines = [
            f"dataset {self.out}: {self.n_grasps:,} grasps in {self.n_chunks} chunks (protocol {self.protocol})",
            f"this run: {self.grasps_run:,} grasps in {self.chunks_run} chunks ({self.chunks_skipped} already done) on "
            f"{self.executor}; wall time {self.wall_time:.1f} s, {self.grasps_per_second:.1f} grasps/s",
            f"zero quality: {self.zero_quality:,} of {self.n_grasps:,} ({100 * self.zero_quality_share:.1f} %)",
            "status: " + ", ".join(f"{k} {v:,}" for k, v in self.status_counts.items()),
        ]
        if self.core_errors:
            lines.append(f"grasps the core raised for (recorded as invalid_input): {self.core_errors}")
        lines.append("quality per shape (e1, e2): mean, std")
        lines += [f"  ({e1:g}, {e2:g})  {q:.4f}  {self.std_quality.get((e1, e2), float('nan')):.4f}"
                  for (e1, e2), q in self.mean_quality.items()]
        return "\n".join(lines)


class _Tally:
    """The summary's counts, added up chunk by chunk (as each is written, or read back after a resume):
    per-shape quality sums (and sums of squares, for the std), zero-quality and status counts."""

    COLUMNS = ["e1", "e2", "quality", "status_name"]

    def __init__(self) -> None:
        self.n = 0
        self.zero = 0
        self.shape_sums: dict[tuple[float, float], list[float]] = {}
        self.status: dict[str, int] = {}

    def add(self, table: Any) -> None:
        e1, e2, q = (_ds.numeric_column(table, c) for c in ("e1", "e2", "quality"))
        self.n += len(q)
        self.zero += int(np.count_nonzero(q == 0.0))
        for a, b in set(zip(e1.tolist(), e2.tolist())):
            m = (e1 == a) & (e2 == b)
            acc = self.shape_sums.setdefault((a, b), [0.0, 0, 0.0])
            acc[0] += float(q[m].sum())
            acc[1] += int(m.sum())
            acc[2] += float(np.dot(q[m], q[m]))
        for name in table.column("status_name").to_pylist():
            self.status[name] = self.status.get(name, 0) + 1

    def merge(self, other: _Tally) -> None:
        self.n += other.n
        self.zero += other.zero
        for shape, (total, count, squares) in other.shape_sums.items():
            acc = self.shape_sums.setdefault(shape, [0.0, 0, 0.0])
            acc[0] += total
            acc[1] += count
            acc[2] += squares
        for name, count in other.status.items():
            self.status[name] = self.status.get(name, 0) + count


def _summarise(root: Path, protocol: SamplingProtocol, tally: _Tally | None = None, **kw: Any) -> GenerateSummary:
    """The run's summary from `tally` (a run that wrote every chunk counted them as it went: reading the
    folder back was ~0.1 s after the last chunk) or, after a resumed run, from the whole folder."""
    if tally is None:
        tally = _Tally()
        tally.add(_ds.load_dataset(root, columns=_Tally.COLUMNS, verify=False))
    means, stds = {}, {}
    for shape in protocol.shapes:
        total, count, squares = tally.shape_sums.get(tuple(shape), (0.0, 0, 0.0))
        means[tuple(shape)] = total / count if count else float("nan")
        stds[tuple(shape)] = math.sqrt(max(0.0, squares / count - means[tuple(shape)] ** 2)) if count else float("nan")
    return GenerateSummary(out=root, protocol=protocol.name, n_grasps=tally.n, n_chunks=len(protocol.chunks()),
                           zero_quality=tally.zero, mean_quality=means, std_quality=stds,
                           status_counts=dict(sorted(tally.status.items(), key=lambda kv: (-kv[1], kv[0]))), **kw)


def _check_output(out: ChunkOutput, chunk: ChunkSpec) -> None:
    if not isinstance(out, ChunkOutput) or out.chunk_id != chunk.id:
        raise RuntimeError(f"worker returned {type(out).__name__} for chunk {chunk.id}")
    rows = _ds.parquet_rows(out.parquet)  # the file's own footer, not just the worker's word
    if rows != chunk.n or out.rows != chunk.n or not isinstance(out.tally, _Tally) or out.tally.n != chunk.n:
        raise RuntimeError(f"worker returned {rows} rows for chunk {chunk.id}, expected {chunk.n}")


def generate(protocol: Any, out: str | os.PathLike[str], *, workers: int | None = None, executor: Any = None,
             scheduler: Any = None, progress: bool = True, seed: int | None = None, resolution: int = 25,
             hand: str | os.PathLike[str] = "barrett", object_material: str = "metal",
             contact_threshold: float = 0.2, tester_options: dict[str, Any] | None = None,
             retries: int = 1, connect_timeout: float | None = None) -> GenerateSummary:
    """Test every grasp of `protocol` and write the dataset folder `out`; returns a GenerateSummary.

    Parameters
    ----------
    protocol : a SamplingProtocol (sqgrasp.sampling) or a name: 'paper', 'fig3', 'noise'.
    out : the dataset folder: new, empty, or one an earlier run of the same configuration left (its
        finished chunks are kept and skipped). Another configuration there is refused (ValueError).
    workers : processes of the local pool (default: every core); 0 runs the chunks in this process.
    executor : any concurrent.futures.Executor (or a dask.distributed.Client) to run the chunks on
        instead; the worker function `_task` and its arguments are picklable and importable.
    scheduler : a dask.distributed scheduler address 'tcp://HOST:PORT' (a Client is opened and closed
        here), a Client, or a cluster object; its workers need sqgrasp installed.
    progress : show a tqdm progress bar (grasps, grasps/s, time left) on stderr.
    seed : the sampling seed (default: the protocol's own; 0 for a named protocol).
    resolution, hand, object_material, contact_threshold, tester_options : the tester set-up (see
        tester_config); the defaults are the paper's (25 x 25 meshes, the Barrett hand, metal, 0.2 mm).
    retries : how many times a chunk whose worker raised is tried again before it is reported.
    connect_timeout : seconds to wait for the dask scheduler at a `scheduler` address (default: dask's
        configuration, 30 s); an unreachable one raises ConnectionError naming the address.

    Every argument is checked, the hand loaded and the folder prepared before any grasp is tested. If a
    chunk fails in every attempt, the run still does all the others, then raises GenerationError.

    The local pool starts its workers with 'spawn', so a script that calls generate needs the usual
    `if __name__ == "__main__":` guard; without it the workers notice and generate raises
    GenerationError saying so.
    """
    _refuse_in_spawned_main()
    t_start = time.perf_counter()
    proto = _as_protocol(protocol, seed)
    if executor is not None and scheduler is not None:
        raise ValueError("pass executor= or scheduler=, not both")
    if workers is not None:
        if executor is not None or scheduler is not None:
            raise ValueError("workers= sizes the local process pool: leave it out with executor= or scheduler=")
        workers = integer("workers", workers, low=0, high=4096)
    if executor is not None and not isinstance(executor, cf.Executor) and not hasattr(executor, "submit"):
        raise TypeError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if not isinstance(progress, (bool, np.bool_)):
        raise TypeError(f"progress must be a bool, got {type(progress).__name__}")
    retries = integer("retries", retries, low=0, high=100)
    if connect_timeout is not None:
        connect_timeout = real("connect_timeout", connect_timeout, low=0.0, low_open=True)
    config = tester_config(resolution=resolution, hand=hand, object_material=object_material,
                           contact_threshold=contact_threshold, tester_options=tester_options)
    # A local pool is started first, so its workers start up while the set-up below runs.
    local = executor is None and scheduler is None
    runner = _make_runner(workers, None, None, "") if local else None
    try:
        manifest = build_manifest(proto, config)
        chunks = proto.chunks()
        # The first tester is built here, so a bad set-up fails before any work is sent out.
        _tester(chunks[0], config)
        if runner is None:
            runner = _make_runner(workers, executor, scheduler, manifest["config_sha256"][:12],  # connects only
                                  connect_timeout)
    except BaseException:
        if runner is not None:
            runner.close(cancel=True)
        raise
    try:
        root = _check_folder(out)
        with _FolderLock(root):
            _open_dataset(root, manifest)
            states = _ds.chunk_states(root, manifest, verify=True)
            todo = []
            for c, s in zip(chunks, states):
                if not s.done:
                    for p in _ds.chunk_paths(root, c.id):
                        p.unlink(missing_ok=True)  # damaged or half-written: never read, written again
                    todo.append(c)
            skipped = len(chunks) - len(todo)
            failed, stats = _run(runner, todo, config, root, manifest, proto, progress, retries)
    except BaseException:
        runner.close(cancel=True)
        raise
    wall = time.perf_counter() - t_start
    if failed:
        done = len(chunks) - len(failed)
        listed = "\n".join(f"  {cid}: {msg}" for cid, msg in list(failed.items())[:20])
        more = f"\n  ... and {len(failed) - 20} more" if len(failed) > 20 else ""
        raise GenerationError(
            f"{len(failed)} of {len(chunks)} chunks failed ({retries + 1} attempt{'s' if retries else ''} each); the "
            f"{done} finished chunks are kept in {root} and a rerun of the same command retries only the rest:\n"
            f"{listed}{more}", failed, root)
    tally = stats.pop("tally") if skipped == 0 else None
    return _summarise(root, proto, tally, chunks_run=len(todo), chunks_skipped=skipped,
                      grasps_run=sum(c.n for c in todo), wall_time=wall, executor=runner.description,
                      core_errors=stats["core_errors"], worker_seconds=stats["worker_seconds"])


def _run(runner: Any, todo: list[ChunkSpec], config: TesterConfig, root: Path, manifest: dict[str, Any],
         proto: SamplingProtocol, progress: bool, retries: int) -> tuple[dict[str, str], dict[str, Any]]:
    from tqdm import tqdm

    done_grasps = proto.n_grasps - sum(c.n for c in todo)
    bar = tqdm(total=proto.n_grasps, initial=done_grasps, unit="grasp", desc=f"sqgrasp {proto.name}",
               disable=not progress, dynamic_ncols=True, smoothing=0.05, file=sys.stderr)
    queue = list(reversed(todo))  # pop() takes chunks in canonical order
    inflight: dict[Any, ChunkSpec] = {}
    attempts: dict[str, int] = {}
    failed: dict[str, str] = {}
    stats: dict[str, Any] = {"core_errors": 0, "worker_seconds": 0.0, "tally": _Tally()}
    sha = manifest["config_sha256"]
    try:
        while queue or inflight:
            while queue and len(inflight) < runner.window:
                c = queue.pop()
                inflight[runner.submit(c, config)] = c
            for fut in runner.wait(inflight):
                c = inflight.pop(fut)
                try:
                    result = fut.result()
                    _check_output(result, c)
                except Exception as exc:  # noqa: BLE001 - a chunk's failure is retried, then reported
                    if getattr(runner, "unguarded_main", lambda: False)():
                        raise GenerationError(UNGUARDED_MAIN_MESSAGE, {}, root) from None
                    attempts[c.id] = attempts.get(c.id, 0) + 1
                    if attempts[c.id] <= retries:
                        queue.append(c)
                    else:
                        failed[c.id] = f"{type(exc).__name__}: {exc}".strip()
                    continue
                _ds.write_chunk(root, c.id, result.parquet, sha, rows=result.rows)
                stats["tally"].merge(result.tally)
                stats["core_errors"] += result.core_errors
                stats["worker_seconds"] += result.seconds
                bar.update(c.n)
    finally:
        bar.close()
    runner.close(cancel=False)
    return dict(sorted(failed.items())), stats


# `sqgrasp.generate(...)` calls generate(); `sqgrasp.generate.run_chunk` and the rest stay reachable.
class _CallableModule(types.ModuleType):
    def __call__(self, *args: Any, **kwargs: Any) -> GenerateSummary:
        return generate(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
