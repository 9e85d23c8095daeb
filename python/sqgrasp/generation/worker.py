"""What runs in a worker process: a cache of hands and testers (each object's tester built once per
process from the chunk's ObjectSpec), one chunk's grasps tested in one batch call, and the chunk task
whose result (the rows encoded as the chunk's Parquet file, and the summary's counts) is sent back to
the collecting process."""

from __future__ import annotations

import os
import socket
import threading
import time
import types
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import dataset as _ds
from ..sampling import ChunkSpec, GraspSet
from .config import TesterConfig, hand_file, tester_config

__all__ = ["ChunkOutput", "Tally", "clear_caches", "load_hand", "run_chunk", "task", "tester_for"]

_LOCK = threading.Lock()
_HANDS: dict[tuple[str, str | None], Any] = {}
_TESTERS: OrderedDict[tuple[Any, ...], Any] = OrderedDict()
_MAX_TESTERS = 64


def load_hand(config: TesterConfig) -> Any:
    key = (config.hand, config.hand_sha256)
    with _LOCK:
        hand = _HANDS.get(key)
        if hand is not None:
            return hand
        from ..hand import barrett_hand, load_hand

        hand = barrett_hand() if config.hand == "barrett" else load_hand(config.hand)
        if config.hand_sha256 is not None:
            source = getattr(hand, "source", None) or hand_file(config.hand)
            sha = _ds.file_sha256(source)
            if sha != config.hand_sha256:
                raise RuntimeError(f"the hand file {source} on {socket.gethostname()} has SHA-256 {sha[:16]}..., the "
                                   f"run was configured with {config.hand_sha256[:16]}...: install the same sqgrasp "
                                   "(or hand file) on every worker")
        _HANDS[key] = hand
        return hand


def tester_for(chunk: ChunkSpec, config: TesterConfig) -> Any:
    """This process's tester for the chunk's object and `config` (built from the chunk's ObjectSpec on
    first use, then cached by (spec, config))."""
    key = (chunk.object, config)
    with _LOCK:
        t = _TESTERS.get(key)
        if t is not None:
            _TESTERS.move_to_end(key)
            return t
    hand = load_hand(config)
    from ..tester import GraspTester

    t = GraspTester.for_object(hand, chunk.object.build(), config.resolution, **config.tester_kwargs())
    with _LOCK:
        t = _TESTERS.setdefault(key, t)
        _TESTERS.move_to_end(key)
        while len(_TESTERS) > _MAX_TESTERS:
            _TESTERS.popitem(last=False)
    return t


def clear_caches() -> None:
    """Forget the cached hands and testers of this process (for tests)."""
    with _LOCK:
        _HANDS.clear()
        _TESTERS.clear()


def _status_code(name: str) -> int:
    from ..tester import STATUS_NAMES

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
            link_mask=np.zeros(n, dtype=np.uint64), dofs=np.full((n, d), np.nan),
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
    from ..tester import STATUS_NAMES

    grasps = chunk.sample()
    tester = tester_for(chunk, config)
    result, errors = _test_batch(tester, grasps)
    dynamics = None
    options = config.dynamics_options()
    if options is not None:  # single-threaded too: a worker process is one core's share
        from ..dynamics import validate_arrays

        dynamics = validate_arrays(tester, np.asarray(result.status) == 0, result.palm_pose, result.joints, options,
                                   threads=1)
    table = _ds.rows_table(grasps, result, link_names=list(tester.hand.link_names),
                           dof_names=list(tester.hand.dof_names), status_names=STATUS_NAMES, dynamics=dynamics)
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


def task(chunk: ChunkSpec, config: TesterConfig) -> ChunkOutput:
    """The unit of work sent to executors (module level, so spawn-started workers can import it)."""
    t0 = time.perf_counter()
    table, errors = _chunk_table(chunk, config)
    tally = Tally()
    tally.add(table)
    return ChunkOutput(chunk.id, _ds.encode_chunk(table), table.num_rows, tally, time.perf_counter() - t0,
                       socket.gethostname(), os.getpid(), errors)



class Tally:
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

    def merge(self, other: Tally) -> None:
        self.n += other.n
        self.zero += other.zero
        for shape, (total, count, squares) in other.shape_sums.items():
            acc = self.shape_sums.setdefault(shape, [0.0, 0, 0.0])
            acc[0] += total
            acc[1] += count
            acc[2] += squares
        for name, count in other.status.items():
            self.status[name] = self.status.get(name, 0) + count


