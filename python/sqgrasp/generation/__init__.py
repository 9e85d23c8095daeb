"""Dataset generation (`sqgrasp.generate`): test every grasp of a sampling protocol with the C++ grasp tester, on a local
process pool, any concurrent.futures executor or a dask.distributed cluster, into a resumable dataset
folder (see sqgrasp.dataset for the layout and the columns).

    import sqgrasp
    from sqgrasp.sampling import paper_protocol
    summary = sqgrasp.generate(paper_protocol(seed=0), "data/paper")     # or sqgrasp.generate("paper", ...)
    table = sqgrasp.load_dataset("data/paper")

The package's parts, in the order work flows: `config` (the named protocols and how grasps are tested:
TesterConfig, the dataset configuration recorded in the manifest), `worker` (what runs in a worker
process: its tester cache and the chunk task), `runners` (where the tasks run: this process, a local
process pool, any executor, a dask cluster, behind one protocol) and `run` (`generate` itself: folder,
manifest, the run loop, the summary). The dataset folder's layout, lock and manifest format belong to
sqgrasp.dataset.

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
the package version and the feature layout, plus the chunk ids in canonical order; with `validate=` also
every dynamic validation option (config "dynamics"; absent without it, so such datasets are as before). An existing folder with
a different configuration is refused, naming the fields that differ.
"""

from __future__ import annotations

from .config import PROTOCOLS, TesterConfig, dataset_config, make_protocol, tester_config
from .run import GenerateSummary, GenerationError, generate
from .worker import ChunkOutput, run_chunk

__all__ = ["PROTOCOLS", "ChunkOutput", "GenerateSummary", "GenerationError", "TesterConfig", "dataset_config",
           "generate", "make_protocol", "run_chunk", "tester_config"]
