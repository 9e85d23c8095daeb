"""`generate`: check everything, prepare the dataset folder (lock, manifest), run the chunks that are not
finished on a runner, write each chunk as it arrives, and summarise."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import dataset as _ds
from .._validate import integer, real
from ..sampling import ChunkSpec, SamplingProtocol, shape_key
from .config import TesterConfig, as_protocol, dataset_config, tester_config
from .runners import UNGUARDED_MAIN_MESSAGE, UnguardedMainError, make_runner, refuse_in_spawned_main
from .worker import ChunkOutput, Tally, load_hand, tester_for

__all__ = ["GenerateSummary", "GenerationError", "generate"]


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



def _summarise(root: Path, protocol: SamplingProtocol, tally: Tally | None = None, **kw: Any) -> GenerateSummary:
    """The run's summary from `tally` (a run that wrote every chunk counted them as it went: reading the
    folder back was ~0.1 s after the last chunk) or, after a resumed run, from the whole folder."""
    if tally is None:
        tally = Tally()
        tally.add(_ds.load_dataset(root, columns=Tally.COLUMNS, verify=False))
    means, stds = {}, {}
    for shape in map(shape_key, protocol.shapes):
        total, count, squares = tally.shape_sums.get(shape, (0.0, 0, 0.0))
        means[shape] = total / count if count else float("nan")
        stds[shape] = math.sqrt(max(0.0, squares / count - means[shape] ** 2)) if count else float("nan")
    return GenerateSummary(out=root, protocol=protocol.name, n_grasps=tally.n, n_chunks=len(protocol.chunks()),
                           zero_quality=tally.zero, mean_quality=means, std_quality=stds,
                           status_counts=dict(sorted(tally.status.items(), key=lambda kv: (-kv[1], kv[0]))), **kw)


def _check_output(out: ChunkOutput, chunk: ChunkSpec) -> None:
    if not isinstance(out, ChunkOutput) or out.chunk_id != chunk.id:
        raise RuntimeError(f"worker returned {type(out).__name__} for chunk {chunk.id}")
    rows = _ds.parquet_rows(out.parquet)  # the file's own footer, not just the worker's word
    if rows != chunk.n or out.rows != chunk.n or not isinstance(out.tally, Tally) or out.tally.n != chunk.n:
        raise RuntimeError(f"worker returned {rows} rows for chunk {chunk.id}, expected {chunk.n}")


def generate(protocol: Any, out: str | os.PathLike[str], *, workers: int | None = None, executor: Any = None,
             scheduler: Any = None, progress: bool = True, seed: int | None = None, resolution: int = 25,
             hand: str | os.PathLike[str] = "barrett", object_material: str = "metal",
             contact_threshold: float = 0.2, tester_options: dict[str, Any] | None = None,
             retries: int = 1, connect_timeout: float | None = None, validate: Any = None) -> GenerateSummary:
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
    validate : None (the default: the kinematic test only; the files are exactly those of a sqgrasp without
        it), a protocol name ("six_axis"), a sqgrasp.dynamics.DynamicsOptions or a dict of its fields:
        each chunk's ok grasps are also validated in Bullet (single-threaded in its worker) and the rows
        gain held, dyn_outcome and dyn_displacement. Recorded in the manifest (config "dynamics"), so a
        folder generated with other validation options (or none) is refused, like any other difference.

    Every argument is checked, the hand loaded and the folder prepared before any grasp is tested. If a
    chunk fails in every attempt, the run still does all the others, then raises GenerationError.

    The local pool starts its workers with 'spawn', so a script that calls generate needs the usual
    `if __name__ == "__main__":` guard; without it the workers notice and generate raises
    GenerationError saying so.
    """
    refuse_in_spawned_main()
    t_start = time.perf_counter()
    proto = as_protocol(protocol, seed)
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
                           contact_threshold=contact_threshold, tester_options=tester_options, validate=validate)
    # A local pool is started first, so its workers start up while the set-up below runs.
    local = executor is None and scheduler is None
    runner = make_runner(workers, None, None, "") if local else None
    try:
        chunks = proto.chunks()
        manifest = _ds.new_manifest(dataset_config(proto, config, load_hand(config)), [c.id for c in chunks],
                                    proto.n_per_position)
        # The first tester is built here, so a bad set-up fails before any work is sent out.
        tester_for(chunks[0], config)
        if runner is None:
            runner = make_runner(workers, executor, scheduler, manifest["config_sha256"][:12],  # connects only
                                  connect_timeout)
    except BaseException:
        if runner is not None:
            runner.close(cancel=True)
        raise
    try:
        root = _ds.check_folder(out)
        with _ds.FolderLock(root):
            _ds.open_dataset(root, manifest)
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
    stats: dict[str, Any] = {"core_errors": 0, "worker_seconds": 0.0, "tally": Tally()}
    sha = manifest["config_sha256"]
    try:
        while queue or inflight:
            while queue and len(inflight) < runner.window:
                c = queue.pop()
                try:
                    inflight[runner.submit(c, config)] = c
                except UnguardedMainError:
                    raise GenerationError(UNGUARDED_MAIN_MESSAGE, {}, root) from None
            for fut in runner.wait(inflight):
                c = inflight.pop(fut)
                try:
                    result = fut.result()
                    _check_output(result, c)
                except Exception as exc:  # noqa: BLE001 - a chunk's failure is retried, then reported
                    if isinstance(exc, UnguardedMainError) or getattr(runner, "unguarded_main", lambda: False)():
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


