"""Where chunk tasks run, behind one protocol (`Runner`: submit, wait, close, a window of tasks in
flight and a description): this process, a local spawn-started process pool, any
concurrent.futures executor, or a dask.distributed cluster."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import threading
import time
from pathlib import Path
from typing import Any, Protocol
from collections.abc import Iterable

from .._validate import available_cores
from ..sampling import ChunkSpec
from .config import TesterConfig
from .worker import task

__all__ = ["Runner", "UNGUARDED_MAIN_MESSAGE", "UnguardedMainError", "make_runner", "refuse_in_spawned_main"]


class Runner(Protocol):
    """What the run loop needs of a place to run chunk tasks."""

    window: int  # how many tasks to keep in flight
    description: str  # for the summary, e.g. "local process pool (2 workers)"

    def submit(self, chunk: ChunkSpec, config: TesterConfig) -> Any:
        """Start `task(chunk, config)`; returns a future."""

    def wait(self, futures: Iterable[Any]) -> set[Any]:
        """Block until at least one of `futures` is done; return the done ones."""

    def close(self, cancel: bool) -> None:
        """Release the runner's resources (cancelling pending tasks with `cancel`)."""


class UnguardedMainError(RuntimeError):
    """A spawned worker found the caller's main script calling generate() at import time."""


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
            fut.set_result(task(chunk, config))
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


def refuse_in_spawned_main() -> None:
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
            return self.pool.submit(task, chunk, config)
        except cf.process.BrokenProcessPool:  # a worker died (e.g. killed): start a fresh pool
            if self.unguarded_main():
                raise UnguardedMainError(UNGUARDED_MAIN_MESSAGE) from None
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = self._new()
            return self.pool.submit(task, chunk, config)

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
        fut = self.executor.submit(task, chunk, config)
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
        fut = self.client.submit(task, chunk, config, key=f"sqgrasp-{self.run_key}-{chunk.id}-{self.attempt}",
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


def make_runner(workers: int | None, executor: Any, scheduler: Any, run_key: str,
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
    n = available_cores() if workers is None else workers
    return _InlineRunner() if n == 0 else _PoolRunner(n)


