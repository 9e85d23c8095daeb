"""Dataset generation end to end: process pool, executors and a real dask LocalCluster give the same rows;
kill -9 and resume; damaged chunks regenerated; configurations never mixed; the manifest's counts;
canonical order; bad input refused before any work; failures retried, then reported."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import fcntl
import json
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("sqgrasp.tester", reason="needs the grasp tester (sqgrasp.tester)")
pytest.importorskip("sqgrasp.hand", reason="needs the hand model (sqgrasp.hand)")

import pyarrow as pa  # noqa: E402

import sqgrasp  # noqa: E402
from sqgrasp import dataset as ds  # noqa: E402
from sqgrasp import generation as gen  # noqa: E402
from sqgrasp.generation import run as gen_run, worker  # noqa: E402
from sqgrasp.sampling import grid_protocol, paper_protocol  # noqa: E402

RES = 12  # coarse meshes: the tests check the plumbing, not the physics
SMALL = grid_protocol([(1.0, 1.0), (0.5, 1.5)], etas=[0.0, 0.6], omegas=[0.4], n_per_position=5, seed=7, name="small")
REPO = Path(__file__).resolve().parents[2]


def _same_rows(a: pa.Table, b: pa.Table) -> None:
    """Row for row equality of every column but the measured stage times (NaN equal to NaN)."""
    names = [n for n in a.column_names if not n.startswith("time_")]
    assert names == [n for n in b.column_names if not n.startswith("time_")]
    assert a.num_rows == b.num_rows
    for n in names:
        ca, cb = a.column(n).combine_chunks(), b.column(n).combine_chunks()
        if pa.types.is_fixed_size_list(ca.type):
            ca, cb = ca.flatten(), cb.flatten()
        if pa.types.is_floating(ca.type):
            np.testing.assert_array_equal(ca.to_numpy(), cb.to_numpy(), err_msg=n)
        else:
            assert ca.to_pylist() == cb.to_pylist(), n


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, pa.Table, Any]:
    """SMALL generated in this process (workers=0): the rows every other run must reproduce."""
    out = tmp_path_factory.mktemp("ref") / "small"
    summary = sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    return out, sqgrasp.load_dataset(out), summary


def test_reference_dataset_layout_and_manifest(reference: tuple[Path, pa.Table, Any]) -> None:
    out, table, summary = reference
    m = ds.read_manifest(out)
    cfg = m["config"]
    assert m["chunks"] == [c.id for c in SMALL.chunks()] and m["n_grasps"] == 20 == table.num_rows
    assert cfg["protocol"]["name"] == "small" and cfg["seed"] == 7 and cfg["protocol"]["n_per_position"] == 5
    assert cfg["protocol"]["shapes"] == [[1.0, 1.0], [0.5, 1.5]] and cfg["protocol"]["positions"] == [[0.0, 0.4], [0.6, 0.4]]
    assert cfg["mesh"]["resolution"] == RES and cfg["object_material"] == "metal" and cfg["contact_threshold"] == 0.2
    assert cfg["hand"]["file"] == "barrett.json" and len(cfg["hand"]["sha256"]) == 64
    assert cfg["tester_options"]["compute_volume"] is True and cfg["sqgrasp_version"] == sqgrasp.__version__
    for cid in m["chunks"]:
        side = json.loads((out / "chunks" / f"{cid}.json").read_text())
        assert side["rows"] == 5 and side["sha256"] == ds.file_sha256(out / "chunks" / f"{cid}.parquet")
    assert not list(out.rglob("*.tmp"))
    # the protocol can be rebuilt from the manifest alone
    assert ds.protocol_from_manifest(m).sample().equals(SMALL.sample())
    # rows: grasp parameters, features, results
    g = SMALL.sample()
    np.testing.assert_array_equal(table.column("roll").to_numpy(), g.roll)
    np.testing.assert_array_equal(np.column_stack([table.column(f).to_numpy() for f in ds.FEATURE_COLUMNS]), g.features())
    assert table.column("chunk_id").to_pylist() == g.chunk_id.tolist()
    from sqgrasp.tester import STATUS_NAMES

    status = table.column("status").to_numpy()
    assert table.column("status_name").to_pylist() == [STATUS_NAMES[s] for s in status]
    names = cfg["hand"]["link_names"]
    for mask, links in zip(table.column("link_mask").to_pylist(), table.column("links_in_contact").to_pylist()):
        assert links == ";".join(n for i, n in enumerate(names) if mask >> i & 1)
    assert table.schema.field("link_mask").type == pa.uint64()
    assert table.schema.field("palm_pose").type.list_size == 16
    assert [f"dof_{n}" for n in cfg["hand"]["dof_names"]] == [c for c in table.column_names if c.startswith("dof_")]
    assert {f"time_{s}" for s in ds.STAGES} <= set(table.column_names)
    assert np.all(table.column("quality").to_numpy() >= 0.0)
    # the summary
    assert summary.n_grasps == 20 and summary.grasps_run == 20 and summary.chunks_skipped == 0
    assert set(summary.mean_quality) == set(SMALL.shapes)
    q = table.column("quality").to_numpy()
    assert summary.zero_quality == int(np.sum(q == 0))
    assert summary.mean_quality[(1.0, 1.0)] == pytest.approx(q[:10].mean())
    text = str(summary)
    assert "grasps/s" in text and "zero quality" in text and "(0.5, 1.5)" in text
    # A run that finds every chunk done summarises the folder read back; the one that wrote them
    # counted as it went: the same summary.
    again = sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    assert again.chunks_skipped == len(SMALL.chunks()) and again.grasps_run == 0
    assert (again.n_grasps, again.zero_quality, again.status_counts) == (summary.n_grasps, summary.zero_quality,
                                                                         summary.status_counts)
    assert again.mean_quality == pytest.approx(summary.mean_quality)
    names = table.column("status_name").to_pylist()
    assert summary.status_counts == {n: names.count(n) for n in sorted(set(names), key=lambda n: (-names.count(n), n))}


def test_process_pool_any_workers_and_executors_give_the_same_rows(reference: tuple[Path, pa.Table, Any],
                                                                    tmp_path: Path) -> None:
    _, ref, _ = reference
    for workers in (1, 2):
        s = sqgrasp.generate(SMALL, tmp_path / f"w{workers}", workers=workers, progress=False, resolution=RES)
        assert "process pool" in s.executor
        _same_rows(sqgrasp.load_dataset(tmp_path / f"w{workers}"), ref)

    class Shuffled(cf.ThreadPoolExecutor):
        """Finishes chunks in a random order."""

        def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future:
            delay = random.Random(args[0].id).uniform(0.0, 0.05)
            return super().submit(lambda: (time.sleep(delay), fn(*args, **kwargs))[1])

    with Shuffled(max_workers=4) as ex:
        sqgrasp.generate(SMALL, tmp_path / "shuffled", executor=ex, progress=False, resolution=RES)
    t = sqgrasp.load_dataset(tmp_path / "shuffled")
    _same_rows(t, ref)
    # canonical order whatever the completion order: chunk by chunk, grasps in sampling order
    assert t.column("chunk_index").to_pylist() == sorted(t.column("chunk_index").to_pylist())
    assert t.column("grasp_index").to_pylist() == list(range(5)) * 4


def test_dask_local_cluster_gives_the_same_rows(reference: tuple[Path, pa.Table, Any], tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    _, ref, _ = reference
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        s = sqgrasp.generate(SMALL, tmp_path / "dask", scheduler=address, progress=False, resolution=RES)
        assert "dask" in s.executor and s.grasps_run == 20
        _same_rows(sqgrasp.load_dataset(tmp_path / "dask"), ref)
        with distributed.Client(cluster) as client:  # a Client passed in is used, not closed
            sqgrasp.generate(SMALL, tmp_path / "client", executor=client, progress=False, resolution=RES)
            assert client.status == "running"
        _same_rows(sqgrasp.load_dataset(tmp_path / "client"), ref)


def test_paper_protocol_counts_through_the_manifest() -> None:
    proto, config = paper_protocol(seed=0), gen.tester_config()
    m = ds.new_manifest(gen.dataset_config(proto, config, worker.load_hand(config)), [c.id for c in proto.chunks()],
                        proto.n_per_position)
    p = m["config"]["protocol"]
    assert len(p["positions"]) == 16 and m["rows_per_chunk"] == 100 == p["n_per_position"]
    assert sum(1 for eta, _ in p["positions"] if math.isclose(eta, math.pi / 2)) == 1  # the pole, once
    assert len(p["shapes"]) == 9 and m["n_chunks"] == 144 and m["n_grasps"] == 14_400
    per_shape = {tuple(s): 0 for s in p["shapes"]}
    for cid in m["chunks"]:
        per_shape[tuple(p["shapes"][int(cid.split("-s")[1][:2])])] += m["rows_per_chunk"]
    assert set(per_shape.values()) == {1600}
    assert m["chunks"][0] == "paper-s00-p000" and m["chunks"][-1] == "paper-s08-p015"
    assert m["config"]["mesh"]["resolution"] == 25 and m["config"]["seed"] == 0


def test_damaged_chunks_are_detected_and_regenerated(reference: tuple[Path, pa.Table, Any], tmp_path: Path) -> None:
    _, ref, _ = reference
    out = tmp_path / "d"
    sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    ids = [c.id for c in SMALL.chunks()]
    path = lambda i: out / "chunks" / f"{ids[i]}.parquet"  # noqa: E731
    data = path(0).read_bytes()
    path(0).write_bytes(data[: len(data) // 2])                       # truncated
    data = bytearray(path(1).read_bytes())
    data[len(data) // 3] ^= 0xFF
    path(1).write_bytes(bytes(data))                                   # same size, corrupt
    (out / "chunks" / f"{ids[2]}.json").unlink()                      # sidecar lost (killed before it landed)
    (out / "chunks" / f".{ids[3]}.parquet.123.abcd.tmp").write_bytes(b"half a file")  # a stray temporary
    with pytest.raises(ValueError, match=r"incomplete: 3 of 4 chunks") as err:
        sqgrasp.load_dataset(out)
    assert "truncated" in str(err.value) and "corrupt" in str(err.value) and "no sidecar" in str(err.value)
    part = sqgrasp.load_dataset(out, allow_partial=True)
    assert part.column("chunk_id").to_pylist() == [ids[3]] * 5
    s = sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    assert (s.chunks_run, s.chunks_skipped, s.grasps_run) == (3, 1, 15)
    assert not list(out.rglob("*.tmp"))
    _same_rows(sqgrasp.load_dataset(out), ref)
    again = sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    assert (again.chunks_run, again.chunks_skipped) == (0, 4)


def test_a_different_configuration_is_refused_never_mixed(reference: tuple[Path, pa.Table, Any]) -> None:
    out, ref, _ = reference
    before = {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()}
    cases = [({"seed": 8}, "seed"), ({"resolution": RES + 1}, "mesh.resolution"),
             ({"object_material": "wood"}, "object_material"), ({"contact_threshold": 0.3}, "contact_threshold"),
             ({"tester_options": {"compute_volume": False}}, "tester_options.compute_volume")]
    for change, name in cases:
        kw = {"resolution": RES, **change}
        with pytest.raises(ValueError, match="different configuration") as err:
            sqgrasp.generate(SMALL, out, workers=0, progress=False, **kw)
        assert name in str(err.value).split("different configuration")[1].split(";")[0]
    other = grid_protocol([(1.0, 1.0), (0.5, 1.5)], etas=[0.0, 0.6], omegas=[0.4], n_per_position=6, seed=7, name="small")
    with pytest.raises(ValueError, match=r"protocol\.n_per_position: existing 5, requested 6"):
        sqgrasp.generate(other, out, workers=0, progress=False, resolution=RES)
    assert {p.name: p.stat().st_mtime_ns for p in (out / "chunks").iterdir()} == before
    _same_rows(sqgrasp.load_dataset(out), ref)


def test_kill_9_mid_run_then_resume_gives_exactly_the_uninterrupted_rows(tmp_path: Path) -> None:
    args = ["--protocol", "paper", "--shapes", "1,1", "0.5,1.5", "--n-per-position", "5", "--seed", "3",
            "--resolution", str(RES), "--workers", "2", "--quiet"]
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sqgrasp", "generate", "--out", str(out)] + args
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if len(list((out / "chunks").glob("*.json"))) >= 3 if (out / "chunks").is_dir() else False:
            break
        time.sleep(0.005)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read().decode()[-2000:]}"
    psutil = pytest.importorskip("psutil")
    workers = psutil.Process(proc.pid).children(recursive=True)
    os.kill(proc.pid, signal.SIGKILL)  # the driver, at a random moment
    proc.wait()
    gone, alive = psutil.wait_procs(workers, timeout=10)  # its pool workers notice and exit
    if alive:
        os.killpg(proc.pid, signal.SIGKILL)  # clean up before failing
    assert not alive, f"pool workers outlived their killed parent: {alive}"
    finished = len(list((out / "chunks").glob("*.json")))
    assert 3 <= finished < 32
    with pytest.raises(ValueError, match="incomplete"):
        sqgrasp.load_dataset(out)
    done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "already done" in done.stdout and "grasps/s" in done.stdout
    assert not list(out.rglob("*.tmp"))
    resumed = sqgrasp.load_dataset(out)
    whole = tmp_path / "whole"
    protocol = gen.make_protocol("paper", seed=3, shapes=[(1.0, 1.0), (0.5, 1.5)], n_per_position=5)
    sqgrasp.generate(protocol, whole, workers=0, progress=False, resolution=RES)
    assert resumed.num_rows == 160
    _same_rows(resumed, sqgrasp.load_dataset(whole))
    assert ds.read_manifest(out)["config"] == ds.read_manifest(whole)["config"]


class _Flaky(cf.ThreadPoolExecutor):
    """Raises inside the task for the chunks in `bad` (the first `times` attempts of each)."""

    def __init__(self, bad: set[str], times: int) -> None:
        super().__init__(max_workers=2)
        self.bad, self.times, self.calls = bad, times, {}
        self.lock = threading.Lock()

    def submit(self, fn: Any, /, *args: Any, **kwargs: Any) -> cf.Future:
        cid = args[0].id
        with self.lock:
            self.calls[cid] = self.calls.get(cid, 0) + 1
            fail = cid in self.bad and self.calls[cid] <= self.times

        def task() -> Any:
            if fail:
                raise RuntimeError(f"worker lost chunk {cid}")
            return fn(*args, **kwargs)

        return super().submit(task)


def test_a_failing_chunk_is_retried_once_then_reported(reference: tuple[Path, pa.Table, Any], tmp_path: Path) -> None:
    _, ref, _ = reference
    ids = [c.id for c in SMALL.chunks()]
    with _Flaky({ids[1]}, times=1) as ex:  # fails once: the retry saves it
        s = sqgrasp.generate(SMALL, tmp_path / "once", executor=ex, progress=False, resolution=RES)
        assert ex.calls[ids[1]] == 2 and s.grasps_run == 20
    _same_rows(sqgrasp.load_dataset(tmp_path / "once"), ref)
    out = tmp_path / "always"
    with _Flaky({ids[1], ids[2]}, times=99) as ex:
        with pytest.raises(gen.GenerationError, match=r"2 of 4 chunks failed") as err:
            sqgrasp.generate(SMALL, out, executor=ex, progress=False, resolution=RES)
        assert ex.calls[ids[1]] == 2 and ex.calls[ids[0]] == 1
    assert set(err.value.failed) == {ids[1], ids[2]} and "worker lost chunk" in str(err.value)
    assert ids[1] in str(err.value) and ids[2] in str(err.value)
    assert sqgrasp.load_dataset(out, allow_partial=True).num_rows == 10  # finished chunks kept
    s = sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    assert s.chunks_run == 2
    _same_rows(sqgrasp.load_dataset(out), ref)


def test_a_grasp_the_core_raises_for_is_recorded_not_fatal() -> None:
    chunk = SMALL.chunks()[0]
    config = gen.tester_config(resolution=RES)
    real = worker.tester_for(chunk, config)
    grasps = chunk.sample()

    class Picky:
        hand = real.hand

        def test_many(self, points: Any, normals: Any, rolls: Any, spreads: Any, **kw: Any) -> Any:
            if np.any(rolls == grasps.roll[2]):
                raise RuntimeError("core failure")
            return real.test_many(points, normals, rolls, spreads, **kw)

    result, errors = worker._test_batch(Picky(), grasps)
    whole = real.test_many(grasps.points, grasps.normals, grasps.roll, grasps.spread, threads=1)
    from sqgrasp.tester import STATUS_NAMES

    assert errors == 1 and STATUS_NAMES[result.status[2]] == "invalid_input" and result.quality[2] == 0.0
    keep = [0, 1, 3, 4]
    np.testing.assert_array_equal(result.status[keep], whole.status[keep])
    np.testing.assert_array_equal(result.quality[keep], whole.quality[keep])

    class Broken(Picky):
        def test_many(self, *a: Any, **kw: Any) -> Any:
            raise RuntimeError("all broken")

    with pytest.raises(RuntimeError, match="all broken"):  # nothing works: the chunk fails (and is retried)
        worker._test_batch(Broken(), grasps)


def test_run_chunk_directly_matches_the_dataset(reference: tuple[Path, pa.Table, Any]) -> None:
    _, ref, _ = reference
    chunk = SMALL.chunks()[3]
    t = gen.run_chunk(chunk, gen.tester_config(resolution=RES))
    assert t.num_rows == 5 and set(t.column("chunk_id").to_pylist()) == {chunk.id}
    _same_rows(t, ref.slice(15, 5).replace_schema_metadata(None))
    with pytest.raises(TypeError, match="ChunkSpec"):
        gen.run_chunk("small-s00-p000")
    # What a worker sends back: the chunk's Parquet file as bytes (decoding to the same rows) and the
    # summary's counts for them; bytes that are not a Parquet file are refused.
    out = worker.task(chunk, gen.tester_config(resolution=RES))
    assert out.rows == 5 == ds.parquet_rows(out.parquet) and out.tally.n == 5
    _same_rows(out.table, t)
    q = t.column("quality").to_numpy()
    assert out.tally.zero == int(np.sum(q == 0)) and sum(out.tally.status.values()) == 5
    with pytest.raises(ValueError, match="not a Parquet file"):
        ds.parquet_rows(out.parquet[:-9])
    with pytest.raises(RuntimeError, match="rows for chunk"):
        gen_run._check_output(out, dataclasses.replace(chunk, n=6))


def test_bad_input_is_refused_before_any_work(tmp_path: Path) -> None:
    out = tmp_path / "never"
    bad: list[tuple[dict[str, Any], type, str]] = [
        ({"protocol": "papper"}, ValueError, r"protocol = 'papper' is not a protocol: allowed paper, fig3, noise"),
        ({"protocol": 3}, TypeError, "protocol must be"),
        ({"resolution": 2}, ValueError, r"resolution = 2 is out of range"),
        ({"workers": -1}, ValueError, r"workers = -1 is out of range"),
        ({"seed": -2}, ValueError, r"seed = -2 is out of range"),
        ({"object_material": "cheese"}, ValueError, "not a material"),
        ({"contact_threshold": 0.0}, ValueError, "contact_threshold"),
        ({"tester_options": {"speed": 2}}, ValueError, r"tester_options\['speed'\] is not a GraspTester option"),
        ({"executor": cf.ThreadPoolExecutor(1), "scheduler": "tcp://127.0.0.1:1"}, ValueError, "not both"),
        ({"hand": str(tmp_path / "nohand.json")}, ValueError, r"is neither a shipped hand \(allegro, barrett, panda, robotiq_2f85\) nor an existing hand file"),
        ({"retries": -1}, ValueError, "retries"),
    ]
    for change, exc, msg in bad:
        kw = {"protocol": SMALL, "progress": False, "resolution": RES, **change}
        with pytest.raises(exc, match=msg):
            sqgrasp.generate(kw.pop("protocol"), out, **kw)
        assert not out.exists()
    with pytest.raises(ValueError, match=r"shapes\[0\] e1 = 2.5 is out of range"):
        gen.make_protocol("paper", shapes=[(2.5, 1.0)])
    with pytest.raises(ValueError, match="n_per_position = 0 is out of range"):
        gen.make_protocol("fig3", n_per_position=0)
    with pytest.raises(ValueError, match="exactly one shape"):
        gen.make_protocol("noise", shapes=[(1.0, 1.0), (0.5, 0.5)])
    afile = tmp_path / "a_file"
    afile.write_text("x")
    for target, msg in ((afile, "it is a file"), (afile / "sub", "not writable")):
        with pytest.raises(ValueError, match=msg):
            sqgrasp.generate(SMALL, target, workers=0, progress=False, resolution=RES)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="not empty and holds no sqgrasp dataset"):
        sqgrasp.generate(SMALL, foreign, workers=0, progress=False, resolution=RES)
    dask = pytest.importorskip("dask")
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(ConnectionError, match="could not connect to the dask scheduler at tcp://127.0.0.1:9"):
            sqgrasp.generate(SMALL, tmp_path / "nodask", scheduler="tcp://127.0.0.1:9", progress=False, resolution=RES)
    assert not (tmp_path / "nodask").exists()
    with pytest.raises(ValueError, match="not a dataset folder"):
        sqgrasp.load_dataset(tmp_path)


def test_load_dataset_columns_and_pandas(reference: tuple[Path, pa.Table, Any]) -> None:
    out, ref, _ = reference
    t = sqgrasp.load_dataset(out, columns=["chunk_id", "quality"])
    assert t.column_names == ["chunk_id", "quality"] and t.num_rows == 20
    assert json.loads(t.schema.metadata[b"sqgrasp.manifest"])["chunks"] == [c.id for c in SMALL.chunks()]
    df = sqgrasp.load_dataset(out, as_pandas=True)
    assert list(df.columns) == ref.column_names and len(df) == 20 and df["palm_pose"].iloc[0].shape == (16,)
    with pytest.raises(ValueError, match=r"columns \['nope'\] are not in dataset"):
        sqgrasp.load_dataset(out, columns=["quality", "nope"])
    with pytest.raises(TypeError, match="path must be"):
        sqgrasp.load_dataset(3)


def test_a_folder_being_written_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "busy"
    out.mkdir()
    fd = os.open(out / ".lock", os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(ValueError, match="being written by another sqgrasp generate run"):
            sqgrasp.generate(SMALL, out, workers=0, progress=False, resolution=RES)
    finally:
        os.close(fd)


def test_cli_generate_prints_a_summary_and_reports_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from sqgrasp.cli import main

    out = tmp_path / "cli"
    rc = main(["generate", "--protocol", "noise", "--out", str(out), "--workers", "0", "--resolution", str(RES),
               "--quiet", "--seed", "1"])
    cap = capsys.readouterr()
    assert rc == 0 and cap.err == ""
    assert "160 grasps" in cap.out and "zero quality" in cap.out and "grasps/s" in cap.out and "(1, 1)" in cap.out
    t = sqgrasp.load_dataset(out, as_pandas=True)
    assert len(t) == 160 and np.allclose(t["spread"], math.pi / 3) and list(t["chunk_index"]) == list(range(160))
    for argv, msg in ((["--shapes", "1,x"], "is not a shape"), (["--shapes", "3,1"], "out of range"),
                      (["--protocol", "nope"], "invalid choice"), (["--n-per-position", "0"], "out of range")):
        with pytest.raises(SystemExit) if "invalid" in msg or "not a shape" in msg else _no_exit():
            rc = main(["generate", "--out", str(tmp_path / "x"), "--quiet", "--workers", "0"] + argv)
            assert rc == 2
        assert msg in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


class _no_exit:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *exc: Any) -> bool:
        return False


def test_buffer_built_columns_equal_pyarrow_built_ones() -> None:
    # rows_table builds its columns from numpy buffers (no pandas import in the workers); they must be
    # the arrays pa.array would make: same types and values, strided and empty inputs, bit-packed
    # booleans of any length, non-ASCII strings.
    rng = np.random.default_rng(3)
    m = rng.normal(size=(13, 4))
    for values, type_ in ((m[:, 1], pa.float64()), (np.arange(-5, 8)[::2], pa.int32()),
                          (np.array([0, 1, 2**63 + 5], dtype=np.uint64), pa.uint64()), (np.zeros(0), pa.float64())):
        built = ds._numeric(values, type_)
        assert built.type == type_ and built.equals(pa.array(np.asarray(values), type=type_))
    for n in (0, 1, 7, 8, 9, 70):
        b = rng.random(n) < 0.5
        assert ds._bools(b).equals(pa.array(b.tolist(), type=pa.bool_()))
    words = ["", "palm", "finger1_distal;thumb_distal", "é✓", "x" * 300]
    assert ds._strings(words).equals(pa.array(words, type=pa.string()))
    assert ds._strings([]).equals(pa.array([], type=pa.string()))
    lists = ds._fixed_list(m, 4, pa.float64())
    assert lists.equals(pa.FixedSizeListArray.from_arrays(pa.array(m.reshape(-1)), 4))
    # numeric_column reads chunked, sliced tables.
    t = pa.table({"x": pa.array(np.arange(10.0)), "k": pa.array(np.arange(10), type=pa.int32())})
    tt = pa.concat_tables([t.slice(3, 4), t.slice(1, 2), t.slice(9)])
    np.testing.assert_array_equal(ds.numeric_column(tt, "x"), [3, 4, 5, 6, 1, 2, 9])
    np.testing.assert_array_equal(ds.numeric_column(tt, "k"), [3, 4, 5, 6, 1, 2, 9])
    assert ds.numeric_column(tt, "k").dtype == np.int32


def _as_format_v1(src: Path, dst: Path, *, drop_last_chunk: bool = False) -> None:
    """A copy of dataset `src` as format v1 wrote it: the column link_mask named bodies_in_contact, the
    manifest and sidecars saying v1 (each chunk re-encoded, its sidecar's size and SHA-256 updated)."""
    import shutil

    import pyarrow.parquet as pq

    shutil.copytree(src, dst)
    manifest = json.loads((dst / ds.MANIFEST).read_text())
    manifest["format"] = "sqgrasp.dataset.v1"
    (dst / ds.MANIFEST).write_text(json.dumps(manifest))
    for i, cid in enumerate(manifest["chunks"]):
        path, side = ds.chunk_paths(dst, cid)
        if drop_last_chunk and i == len(manifest["chunks"]) - 1:
            path.unlink()
            side.unlink()
            continue
        table = pq.read_table(path)
        table = table.rename_columns(["bodies_in_contact" if n == "link_mask" else n for n in table.column_names])
        data = ds.encode_chunk(table)
        path.write_bytes(data)
        info = json.loads(side.read_text())
        info.update(format="sqgrasp.dataset.v1", bytes=len(data), sha256=ds.file_sha256(path))
        side.write_text(json.dumps(info))


def test_a_format_v1_dataset_reads_with_today_s_column_names(reference: tuple[Path, pa.Table, Any],
                                                              tmp_path: Path) -> None:
    """v1 called the contact bit mask bodies_in_contact: it reads as link_mask, rows unchanged, and a column
    selection by either name's today's form works; an unfinished v1 dataset is not extended by this version."""
    out, table, _ = reference
    assert "link_mask" in table.column_names and "bodies_in_contact" not in table.column_names
    old = tmp_path / "v1"
    _as_format_v1(out, old)
    _same_rows(ds.load_dataset(old).replace_schema_metadata(None), table.replace_schema_metadata(None))
    picked = ds.load_dataset(old, columns=["link_mask", "quality"])
    assert picked.column_names == ["link_mask", "quality"]
    assert picked.column("link_mask").to_pylist() == table.column("link_mask").to_pylist()
    assert any(m != 0 for m in picked.column("link_mask").to_pylist())
    with pytest.raises(ValueError, match="bodies_in_contact"):
        ds.load_dataset(old, columns=["bodies_in_contact"])  # the old name is not today's column
    # Finished: generating the same configuration again adopts it (nothing to write).
    assert sqgrasp.generate(SMALL, old, workers=0, progress=False, resolution=RES) is not None
    unfinished = tmp_path / "v1_unfinished"
    _as_format_v1(out, unfinished, drop_last_chunk=True)
    with pytest.raises(ValueError, match="unfinished dataset of format 'sqgrasp.dataset.v1'"):
        sqgrasp.generate(SMALL, unfinished, workers=0, progress=False, resolution=RES)


# Dynamic validation as part of generation: tiny (two chunks of three sphere grasps) and a short protocol.
DYN = grid_protocol([(1.0, 1.0)], etas=[0.0, 0.5], omegas=[0.3], n_per_position=3, seed=3, name="dyn")
DYN_OPTIONS = {"settle_time": 0.1, "phase_time": 0.1}


def test_validation_options_are_recorded_with_canonical_types() -> None:
    # 1000 and 1000.0 are one configuration: the same recorded JSON, the same digest (else a resume would
    # see every chunk as written for another configuration)
    a = gen.tester_config(resolution=RES, validate={"density": 1000, "phase_time": 1})
    b = gen.tester_config(resolution=RES, validate={"density": 1000.0, "phase_time": 1.0})
    assert a.dynamics == b.dynamics
    assert ds.digest(dict(a.dynamics)) == ds.digest(dict(b.dynamics))
    assert dict(a.dynamics)["density"] == 1000.0 and isinstance(dict(a.dynamics)["density"], float)
    assert gen.tester_config(resolution=RES).dynamics is None


def test_generate_with_validate_adds_columns_records_them_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "dyn"
    plain = tmp_path / "plain"
    sqgrasp.generate(DYN, plain, workers=0, progress=False, resolution=RES)
    s = sqgrasp.generate(DYN, out, workers=0, progress=False, resolution=RES, validate=DYN_OPTIONS)
    assert s.n_grasps == 6
    table = sqgrasp.load_dataset(out)
    base = sqgrasp.load_dataset(plain)
    assert table.column_names == base.column_names + list(ds.DYNAMICS_COLUMNS)
    assert "held" not in base.column_names  # the default adds nothing...
    m, m_plain = ds.read_manifest(out), ds.read_manifest(plain)
    assert "dynamics" not in m_plain["config"]  # ...and records nothing: the default's digest is unchanged
    assert m_plain["config_sha256"] == ds.digest(m_plain["config"])
    assert m["config"]["dynamics"]["phase_time"] == 0.1 and m["config"]["dynamics"]["protocol"] == "six_axis"
    assert m["config"]["dynamics"]["density"] == 1000.0  # defaults recorded explicitly
    # the kinematic columns are those of the run without validation
    _same_rows(table.select(base.column_names), base)
    # the dynamic columns are GraspTester.validate's on the same grasps
    tester = sqgrasp.GraspTester.for_object(sqgrasp.barrett_hand(), sqgrasp.Superquadric(1.0, 1.0), RES,
                                            compute_volume=True)
    g = DYN.sample()
    b = tester.test_many(g.points, g.normals, g.roll, g.spread, threads=1, validate=DYN_OPTIONS)
    assert table.column("dyn_outcome").to_pylist() == b.dyn_outcome.tolist()
    assert table.column("held").to_pylist() == b.held.tolist()
    np.testing.assert_array_equal(table.column("dyn_displacement").to_numpy(), b.dyn_displacement)
    ok = table.column("status_name").to_numpy(zero_copy_only=False) == "ok"
    dyn_outcome = np.asarray(table.column("dyn_outcome").to_pylist())
    assert np.all((dyn_outcome == "not_run") == ~ok)
    assert np.all(np.isnan(table.column("dyn_displacement").to_numpy()) == ~ok)
    assert table.schema.field("held").type == pa.bool_()
    # resume: a lost chunk is written again, the rows are those of the uninterrupted run
    first = DYN.chunks()[0].id
    (out / "chunks" / f"{first}.json").unlink()
    again = sqgrasp.generate(DYN, out, workers=0, progress=False, resolution=RES, validate=DYN_OPTIONS)
    assert (again.chunks_run, again.chunks_skipped) == (1, 1)
    _same_rows(sqgrasp.load_dataset(out), table)
    # resuming with other validation options, or none, is refused, naming the field
    for other, field in ((None, "dynamics: existing"), ("six_axis", "dynamics.phase_time: existing 0.1, requested 0.5")):
        with pytest.raises(ValueError, match="different configuration") as err:
            sqgrasp.generate(DYN, out, workers=0, progress=False, resolution=RES, validate=other)
        assert field in str(err.value)
    with pytest.raises(ValueError, match=r"(?s)different configuration.*dynamics: existing \(absent\)"):
        sqgrasp.generate(DYN, plain, workers=0, progress=False, resolution=RES, validate=DYN_OPTIONS)
    # bad values are refused by name before any work
    with pytest.raises(ValueError, match="validate = 'wobble' is not a protocol"):
        sqgrasp.generate(DYN, tmp_path / "bad", workers=0, progress=False, resolution=RES, validate="wobble")
    with pytest.raises(ValueError, match="validate = .*time_step"):
        sqgrasp.generate(DYN, tmp_path / "bad", workers=0, progress=False, resolution=RES, validate={"time_step": 0})
    assert not (tmp_path / "bad").exists()
