"""Grasp datasets on disk: a folder of Parquet chunks and a manifest, written crash-safely, read back in
canonical order.

Layout of a dataset folder::

    manifest.json            the configuration (everything needed to reproduce the data) and the chunk ids
    chunks/<chunk id>.parquet  the rows of one chunk (one shape x one start position)
    chunks/<chunk id>.json     its sidecar: row count, byte size and SHA-256 of the Parquet file

Every file is written to a temporary name in the same folder, fsynced and renamed into place
(os.replace), and the sidecar is written only after its Parquet file is in place, so a chunk counts as
finished exactly when its sidecar exists and matches its file. A chunk whose sidecar is missing, unreadable
or does not match (a file truncated or changed after the fact) is not finished: `load_dataset` refuses it
and `sqgrasp.generate` writes it again. Stray `*.tmp` files are left-overs of interrupted writes and are
never read.

Rows (one per grasp, `COLUMNS` in order; angles in radians, lengths in mm, times in seconds):
chunk_id, chunk_index, grasp_index; the shape e1, e2; the grasp parameters eta, omega (eq. (1)'s latitude
and longitude of the start position), roll, spread; the start point px, py, pz and its outward normal
nx, ny, nz; the Table I features f0..f8 (e1, e2, Ux, Uy, Uz, cos roll, sin roll, cos spread, sin spread);
quality (the Ferrari-Canny L1 epsilon, 0 when the grasp is not force-closure or did not run to the end)
and volume; status (the tester's code) and status_name; num_contacts, link_mask (a bit per hand
link, bit i = link i; named bodies_in_contact in format v1, renamed when a v1 dataset is read) and links_in_contact (those links' names joined by ';'); the final DOF values
dof_<name> (one column per hand DOF, named in manifest["config"]["hand"]["dof_names"]); joints and
breakaway (fixed-size lists, one value per joint); palm_pose (the final palm pose, a fixed-size list of 16,
the 4x4 matrix row by row); approach_distance, min_gap; and the stage times time_place, time_approach,
time_close, time_contacts, time_quality. A dataset generated with `validate=` (dynamic validation in
Bullet, recorded as manifest["config"]["dynamics"]) has three more, last: held (bool, False where not run),
dyn_outcome (held, slipped, lost_contact, unstable_start, or not_run where the grasp was not ok) and
dyn_displacement (mm, the object's displacement relative to the palm at the end; NaN where not run).
"""

from __future__ import annotations

import hashlib
import json
import os
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["CHUNK_DIR", "DYNAMICS_COLUMNS", "FEATURE_COLUMNS", "FORMAT", "MANIFEST", "READABLE_FORMATS", "RENAMED_COLUMNS", "STAGES", "ChunkState", "FolderLock", "check_folder",
           "chunk_states", "new_manifest", "open_dataset",
           "config_differences", "load_dataset", "protocol_from_manifest", "read_manifest"]

FORMAT = "sqgrasp.dataset.v2"
"""The format this version writes. v2 renamed the column bodies_in_contact to link_mask (one vocabulary:
a hand's rigid parts are links); every other column and byte is as v1 wrote it."""
READABLE_FORMATS: tuple[str, ...] = ("sqgrasp.dataset.v1", FORMAT)
"""Formats load_dataset reads; a v1 dataset's columns are renamed to v2's as it is read (RENAMED_COLUMNS)."""
RENAMED_COLUMNS: dict[str, dict[str, str]] = {"sqgrasp.dataset.v1": {"bodies_in_contact": "link_mask"}}
"""Identifier of this on-disk layout, stored in every manifest and sidecar."""
MANIFEST = "manifest.json"
CHUNK_DIR = "chunks"
FEATURE_COLUMNS: tuple[str, ...] = tuple(f"f{i}" for i in range(9))
"""The feature columns, in Table I order (see sqgrasp.features.FEATURE_NAMES)."""
STAGES: tuple[str, ...] = ("place", "approach", "close", "contacts", "quality")
"""The tester's stages, in the order of BatchResult.times' columns (columns time_<stage>)."""
_TMP_SUFFIX = ".tmp"


# ---------------------------------------------------------------------------------------------- files

def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def write_atomic(path: Path, data: bytes, sync_dir: bool = True) -> None:
    """Write `data` to `path` through a temporary file in the same folder: write, fsync, os.replace, and
    (with sync_dir) fsync the folder. A reader (or a crash) sees either the old file, no file, or the whole
    new one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{_TMP_SUFFIX}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    if sync_dir:
        _fsync_dir(path.parent)


def _json_text(obj: Any, indent: int = 0) -> str:
    """JSON with one key per line, but lists of numbers (and of lists of numbers) on one line."""
    pad, inner = " " * indent, " " * (indent + 1)
    flat = lambda v: isinstance(v, (int, float, bool)) or v is None  # noqa: E731
    if isinstance(obj, dict) and obj:
        items = [f"{inner}{json.dumps(str(k))}: {_json_text(v, indent + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and obj and not all(flat(v) or (isinstance(v, list) and all(map(flat, v))) for v in obj):
        return "[\n" + ",\n".join(inner + _json_text(v, indent + 1) for v in obj) + "\n" + pad + "]"
    return json.dumps(obj, allow_nan=False, separators=(", ", ": "))


def _json_bytes(obj: Any) -> bytes:
    return (_json_text(obj) + "\n").encode("utf-8")


def canonical_json(obj: Any) -> str:
    """Compact, key-sorted JSON (floats as repr, so they round-trip exactly); the text digests are taken of."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def digest(obj: Any) -> str:
    """SHA-256 (hex) of canonical_json(obj)."""
    return hashlib.sha256(canonical_json(obj).encode("utf-8")).hexdigest()


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def chunk_paths(root: str | os.PathLike[str], chunk_id: str) -> tuple[Path, Path]:
    """(Parquet file, sidecar) of a chunk."""
    d = Path(root) / CHUNK_DIR
    return d / f"{chunk_id}.parquet", d / f"{chunk_id}.json"


def remove_stray_temporaries(root: str | os.PathLike[str]) -> int:
    """Delete left-over temporary files of interrupted writes; returns how many. Only call this while no
    other writer works in the folder (sqgrasp.generate holds the folder's lock)."""
    n = 0
    for d in (Path(root), Path(root) / CHUNK_DIR):
        if d.is_dir():
            for p in d.glob(f".*{_TMP_SUFFIX}"):
                try:
                    p.unlink()
                    n += 1
                except OSError:
                    pass
    return n


# Dictionary-encoded: the string columns (one chunk id, a few statuses and link sets per chunk).
_DICTIONARY_COLUMNS = ["chunk_id", "status_name", "links_in_contact", "dyn_outcome"]


def encode_chunk(table: pa.Table) -> bytes:
    """A chunk's rows as the bytes of its Parquet file. Snappy: a chunk's 100 rows compress to within 3 %
    of zstd's size at a quarter of its time; dictionaries only for the string columns (numeric ones gain
    nothing from them), which made files 8 % smaller and the encoding 20 % faster than the default."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="snappy",
                   use_dictionary=[c for c in _DICTIONARY_COLUMNS if c in table.column_names])
    return sink.getvalue().to_pybytes()


def parquet_rows(data: bytes) -> int:
    """Rows of a Parquet file given as bytes (its footer only); ValueError when they are not one."""
    try:
        return pq.ParquetFile(pa.BufferReader(data)).metadata.num_rows
    except (pa.ArrowException, OSError) as exc:
        raise ValueError(f"not a Parquet file ({len(data)} bytes): {exc}") from exc


def write_chunk(root: str | os.PathLike[str], chunk_id: str, table: pa.Table | bytes, config_sha256: str,
                rows: int | None = None) -> dict[str, Any]:
    """Write a chunk's rows (a table, or its encode_chunk bytes with their row count): the Parquet file
    first (atomically), then its sidecar (atomically); returns the sidecar's content."""
    if isinstance(table, pa.Table):
        data, rows = encode_chunk(table), table.num_rows
    else:
        data = bytes(table)
        if rows is None:
            rows = parquet_rows(data)
    path, side = chunk_paths(root, chunk_id)
    side.unlink(missing_ok=True)  # from here on the chunk is unfinished until the new sidecar lands
    write_atomic(path, data, sync_dir=False)  # the folder is synced once, after the sidecar's rename
    info = {"format": FORMAT, "id": chunk_id, "rows": rows, "bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(), "config_sha256": config_sha256}
    write_atomic(side, _json_bytes(info))
    return info


@dataclass(frozen=True)
class ChunkState:
    """Whether a chunk's files are complete: `done`, or why not (`problem`: missing, no sidecar, a size or
    checksum mismatch, ...)."""

    id: str
    done: bool
    problem: str = ""


def _chunk_state(root: Path, chunk_id: str, rows: int | None, config_sha256: str | None, verify: bool) -> ChunkState:
    path, side = chunk_paths(root, chunk_id)
    if not side.exists():
        return ChunkState(chunk_id, False, "no Parquet file" if not path.exists() else "no sidecar (write interrupted)")
    try:
        info = json.loads(side.read_text(encoding="utf-8"))
        want_rows, want_bytes, want_sha = int(info["rows"]), int(info["bytes"]), str(info["sha256"])
        if info.get("id") != chunk_id:
            return ChunkState(chunk_id, False, f"sidecar names chunk {info.get('id')!r}")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return ChunkState(chunk_id, False, f"unreadable sidecar ({exc})")
    if config_sha256 is not None and info.get("config_sha256") != config_sha256:
        return ChunkState(chunk_id, False, "sidecar written for another configuration")
    if rows is not None and want_rows != rows:
        return ChunkState(chunk_id, False, f"{want_rows} rows recorded, {rows} expected")
    try:
        size = path.stat().st_size
    except OSError:
        return ChunkState(chunk_id, False, "no Parquet file")
    if size != want_bytes:
        return ChunkState(chunk_id, False, f"Parquet file has {size} bytes, sidecar says {want_bytes} (truncated?)")
    if verify and file_sha256(path) != want_sha:
        return ChunkState(chunk_id, False, "Parquet file's SHA-256 does not match its sidecar (corrupt)")
    return ChunkState(chunk_id, True)


def chunk_states(root: str | os.PathLike[str], manifest: dict[str, Any] | None = None,
                 verify: bool = True) -> list[ChunkState]:
    """The state of every chunk of the dataset at `root`, in canonical order. With verify=True each file's
    SHA-256 is checked against its sidecar (otherwise only its size)."""
    root = Path(root)
    manifest = read_manifest(root) if manifest is None else manifest
    rows = int(manifest["rows_per_chunk"])
    sha = str(manifest["config_sha256"])
    return [_chunk_state(root, cid, rows, sha, verify) for cid in manifest["chunks"]]


# ------------------------------------------------------------------------------------------ manifest

def read_manifest(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of the dataset folder `path` (a dict; see sqgrasp.generate for its fields)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    root = Path(path)
    mf = root / MANIFEST
    if not root.is_dir():
        raise ValueError(f"path = {str(root)!r} is not a dataset folder: no such directory")
    if not mf.is_file():
        raise ValueError(f"path = {str(root)!r} is not a dataset folder: it has no {MANIFEST}")
    try:
        manifest = json.loads(mf.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise ValueError(f"{mf} is not valid JSON: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") not in READABLE_FORMATS:
        got = manifest.get("format") if isinstance(manifest, dict) else None
        raise ValueError(f"{mf} is not a sqgrasp dataset manifest: format {got!r}, expected one of "
                         f"{', '.join(map(repr, READABLE_FORMATS))}")
    for key in ("config", "chunks", "rows_per_chunk", "config_sha256"):
        if key not in manifest:
            raise ValueError(f"{mf} lacks the field {key!r}")
    return manifest


def config_differences(existing: Any, requested: Any, prefix: str = "") -> list[str]:
    """Dotted paths where two JSON-like configurations differ, each with both values, e.g.
    `seed: existing 0, requested 1`."""
    out: list[str] = []
    if isinstance(existing, dict) and isinstance(requested, dict):
        for key in list(existing) + [k for k in requested if k not in existing]:
            name = f"{prefix}.{key}" if prefix else str(key)
            if key not in requested:
                out.append(f"{name}: existing {_short(existing[key])}, requested (absent)")
            elif key not in existing:
                out.append(f"{name}: existing (absent), requested {_short(requested[key])}")
            else:
                out.extend(config_differences(existing[key], requested[key], name))
    elif existing != requested:
        out.append(f"{prefix or '(root)'}: existing {_short(existing)}, requested {_short(requested)}")
    return out


def _short(value: Any, limit: int = 80) -> str:
    text = json.dumps(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def protocol_from_manifest(manifest: dict[str, Any]) -> Any:
    """The SamplingProtocol a dataset was generated with (a manifest dict or a dataset folder path)."""
    from .objects import ObjectSpec
    from .sampling import SamplingProtocol

    if not isinstance(manifest, dict):
        manifest = read_manifest(manifest)
    cfg = manifest["config"]
    p = cfg["protocol"]
    shapes = tuple(ObjectSpec.from_json(s) if isinstance(s, dict) else tuple(s) for s in p["shapes"])
    return SamplingProtocol(p["name"], shapes, np.asarray(p["positions"], dtype=np.float64),
                            p["n_per_position"], tuple(p["roll_range"]), tuple(p["spread_range"]), cfg["seed"],
                            p["extent"], bool(p.get("shared_grasps", False)))


# ----------------------------------------------------------------------------------------------- rows

# The columns are built from their numpy buffers (Array.from_buffers) rather than with pa.array: pa.array
# imports pandas on its first call (to check for pandas objects), 0.3 s in every fresh worker process,
# on the critical path of a generate run. The values and types are the same either way.
_NUMPY_TYPES = {pa.float64(): np.float64, pa.int32(): np.int32, pa.uint64(): np.uint64}


def _numeric(values: Any, type_: pa.DataType) -> pa.Array:
    a = np.ascontiguousarray(np.asarray(values).reshape(-1), dtype=_NUMPY_TYPES[type_])
    return pa.Array.from_buffers(type_, len(a), [None, pa.py_buffer(a)])


def _bools(values: Any) -> pa.Array:
    a = np.asarray(values, dtype=bool).reshape(-1)
    return pa.Array.from_buffers(pa.bool_(), len(a), [None, pa.py_buffer(np.packbits(a, bitorder="little"))])


def _strings(values: Sequence[str]) -> pa.Array:
    encoded = [v.encode() for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
    np.cumsum([len(e) for e in encoded], out=offsets[1:])
    return pa.Array.from_buffers(pa.string(), len(encoded), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])


def numeric_column(table: pa.Table, name: str) -> np.ndarray:
    """A float64 or integer column of `table` as one numpy array, read from the Arrow buffers (without
    the pandas import that Array.to_numpy does on first use); columns with nulls go through to_numpy."""
    col = table.column(name)
    dtype = np.dtype(col.type.to_pandas_dtype()) if pa.types.is_floating(col.type) or pa.types.is_integer(col.type) else None
    if dtype is None or col.null_count:
        return col.to_numpy()
    parts = [np.frombuffer(ch.buffers()[1], dtype=dtype, count=len(ch), offset=ch.offset * dtype.itemsize)
             for ch in col.chunks]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)


def _fixed_list(values: np.ndarray, width: int, type_: pa.DataType) -> pa.Array:
    flat = _bools(values) if type_ == pa.bool_() else _numeric(values, type_)
    return pa.FixedSizeListArray.from_arrays(flat, width)


def dof_columns(dof_names: Sequence[str], num_dofs: int) -> list[str]:
    """Column names of the final DOF values: dof_<name>, or dof<i> when names are missing or clash."""
    names = [f"dof_{''.join(ch if ch.isalnum() or ch == '_' else '_' for ch in str(n))}" for n in dof_names]
    if len(names) != num_dofs or len(set(names)) != len(names):
        names = [f"dof{i}" for i in range(num_dofs)]
    return names


DYNAMICS_COLUMNS: tuple[str, ...] = ("held", "dyn_outcome", "dyn_displacement")
"""The columns a dataset generated with dynamic validation has in addition (last, in this order)."""


def rows_table(grasps: Any, result: Any, *, link_names: Sequence[str], dof_names: Sequence[str],
               status_names: Sequence[str], dynamics: Any = None) -> pa.Table:
    """The rows of one batch: a GraspSet and the tester's BatchResult for it, as an Arrow table with the
    columns listed in this module's docstring; with `dynamics` (the batch's sqgrasp.dynamics.DynamicsResult)
    also DYNAMICS_COLUMNS."""
    n = len(grasps)
    feats = grasps.features() if n else np.zeros((0, 9))
    status = np.asarray(result.status, dtype=np.int32)
    masks = np.asarray(result.link_mask, dtype=np.uint64)
    link_cache: dict[int, str] = {}

    def links(mask: int) -> str:
        if mask not in link_cache:
            link_cache[mask] = ";".join(name for b, name in enumerate(link_names) if (mask >> b) & 1)
        return link_cache[mask]

    dofs = np.asarray(result.dofs, dtype=np.float64).reshape(n, -1)
    joints = np.asarray(result.joints, dtype=np.float64).reshape(n, -1)
    breakaway = np.asarray(result.breakaway, dtype=bool).reshape(n, -1)
    pose = np.asarray(result.palm_pose, dtype=np.float64).reshape(n, 16)
    times = np.asarray(result.times, dtype=np.float64).reshape(n, len(STAGES))
    cols: dict[str, Any] = {
        "chunk_id": _strings(grasps.chunk_id.astype(str).tolist()),
        "chunk_index": _numeric(grasps.chunk_index, pa.int32()),
        "grasp_index": _numeric(np.arange(n), pa.int32()),
        "e1": grasps.e1, "e2": grasps.e2, "eta": grasps.eta, "omega": grasps.omega,
        "roll": grasps.roll, "spread": grasps.spread,
        "px": grasps.points[:, 0], "py": grasps.points[:, 1], "pz": grasps.points[:, 2],
        "nx": grasps.normals[:, 0], "ny": grasps.normals[:, 1], "nz": grasps.normals[:, 2],
    }
    for i, name in enumerate(FEATURE_COLUMNS):
        cols[name] = feats[:, i]
    cols["quality"] = np.asarray(result.quality, dtype=np.float64)
    cols["volume"] = np.asarray(result.volume, dtype=np.float64)
    cols["status"] = _numeric(status, pa.int32())
    cols["status_name"] = _strings([status_names[s] if 0 <= s < len(status_names) else f"status_{s}"
                                    for s in status.tolist()])
    cols["num_contacts"] = _numeric(result.num_contacts, pa.int32())
    cols["link_mask"] = _numeric(masks, pa.uint64())
    cols["links_in_contact"] = _strings([links(int(m)) for m in masks.tolist()])
    for i, name in enumerate(dof_columns(dof_names, dofs.shape[1])):
        cols[name] = dofs[:, i]
    cols["joints"] = _fixed_list(joints, joints.shape[1], pa.float64())
    cols["breakaway"] = _fixed_list(breakaway, breakaway.shape[1], pa.bool_())
    cols["palm_pose"] = _fixed_list(pose, 16, pa.float64())
    cols["approach_distance"] = np.asarray(result.approach_distance, dtype=np.float64)
    cols["min_gap"] = np.asarray(result.min_gap, dtype=np.float64)
    for i, stage in enumerate(STAGES):
        cols[f"time_{stage}"] = times[:, i]
    if dynamics is not None:
        names = dynamics.outcome_names
        cols["held"] = _bools(dynamics.held)
        cols["dyn_outcome"] = _strings(names)
        cols["dyn_displacement"] = np.where([o != "not_run" for o in names], dynamics.displacement, np.nan)
    return pa.Table.from_arrays([v if isinstance(v, pa.Array) else _numeric(v, pa.float64()) for v in cols.values()],
                                names=list(cols))


# ------------------------------------------------------------------------------------- writing a folder

def new_manifest(config: dict[str, Any], chunk_ids: Sequence[str], rows_per_chunk: int) -> dict[str, Any]:
    """The manifest of a dataset whose rows `config` decides (JSON-able; its digest is config_sha256),
    split into the chunks `chunk_ids` (canonical order) of `rows_per_chunk` rows each."""
    import datetime
    import platform

    return {
        "format": FORMAT,
        "config": config,
        "config_sha256": digest(config),
        "n_chunks": len(chunk_ids),
        "rows_per_chunk": rows_per_chunk,
        "n_grasps": rows_per_chunk * len(chunk_ids),
        "chunks": list(chunk_ids),
        "created_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "environment": {"python": platform.python_version(), "numpy": np.__version__,
                        "pyarrow": pa.__version__, "platform": platform.platform()},
    }


class FolderLock:
    """An exclusive lock on a dataset folder (fcntl.flock on <out>/.lock, released by the OS if the process
    dies), so two runs never write the same folder at once."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.fd: int | None = None

    def __enter__(self) -> FolderLock:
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


def check_folder(out: Any) -> Path:
    """`out` as a dataset folder to write: made if missing; refused (ValueError) when it is a file, cannot be
    written, or holds other files and no dataset."""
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
    if not (root / MANIFEST).exists():
        foreign = sorted(p.name for p in root.iterdir() if p.name not in (".lock", CHUNK_DIR))
        if foreign:
            raise ValueError(f"out = {str(root)!r} is not empty and holds no sqgrasp dataset ({', '.join(foreign[:3])}"
                             f"{', ...' if len(foreign) > 3 else ''}): choose an empty or new folder")
    return root


def open_dataset(root: Path, manifest: dict[str, Any]) -> None:
    """Under the folder's lock: adopt the existing manifest if it matches, or write the new one."""
    path = root / MANIFEST
    if path.exists():
        existing = read_manifest(root)
        if existing["format"] != FORMAT and any(not s.done for s in chunk_states(root, existing, verify=False)):
            raise ValueError(f"out = {str(root)!r} holds an unfinished dataset of format {existing['format']!r}, "
                             f"which this version ({FORMAT!r}) reads but does not extend (its chunks would differ in "
                             "columns): finish it with the sqgrasp that started it, or generate into another folder")
        diffs = config_differences(existing["config"], manifest["config"])
        if not diffs and existing["chunks"] != manifest["chunks"]:
            diffs = ["chunks: the chunk ids differ"]
        if diffs:
            listed = "\n  ".join(diffs[:12]) + ("\n  ..." if len(diffs) > 12 else "")
            fields = ", ".join(d.split(":", 1)[0] for d in diffs[:12])
            raise ValueError(f"out = {str(root)!r} holds a dataset with a different configuration ({fields}); refusing "
                             f"to mix datasets:\n  {listed}\nuse another output folder, or delete this one to start "
                             "over")
    else:
        write_atomic(path, _json_bytes(manifest))
    (root / CHUNK_DIR).mkdir(exist_ok=True)
    remove_stray_temporaries(root)


# ------------------------------------------------------------------------------------------- reading

def load_dataset(path: str | os.PathLike[str], *, as_pandas: bool = False, allow_partial: bool = False,
                 columns: Iterable[str] | None = None, verify: bool = True) -> Any:
    """Read a dataset folder written by `sqgrasp.generate` into one table, chunks in canonical order
    (the protocol's: shape-major, then position; grasps within a chunk in sampling order).

    Parameters
    ----------
    path : the dataset folder (holding manifest.json).
    as_pandas : return a pandas.DataFrame instead of a pyarrow.Table.
    allow_partial : read the finished chunks of an unfinished dataset; otherwise an unfinished or damaged
        chunk raises ValueError naming it.
    columns : read only these columns (names as in this module's docstring).
    verify : check each chunk file's SHA-256 against its sidecar (otherwise only its size).

    The manifest is attached to the table's schema metadata under b"sqgrasp.manifest" (Arrow only). With
    allow_partial and no chunk finished the table has no columns.
    """
    manifest = read_manifest(path)
    root = Path(path)
    cols = None if columns is None else list(columns)
    if cols is not None:
        for c in cols:
            if not isinstance(c, str):
                raise TypeError(f"columns must be column names (str), got {type(c).__name__} {c!r}")
    states = chunk_states(root, manifest, verify=verify)
    bad = [s for s in states if not s.done]
    if bad and not allow_partial:
        listed = "; ".join(f"{s.id} ({s.problem})" for s in bad[:5]) + ("; ..." if len(bad) > 5 else "")
        raise ValueError(f"dataset {str(root)!r} is incomplete: {len(bad)} of {len(states)} chunks are not finished "
                         f"[{listed}]; rerun the same `sqgrasp generate` command to finish it, or pass "
                         f"allow_partial=True to read the finished chunks")
    renamed = RENAMED_COLUMNS.get(manifest["format"], {})  # an older format's names -> today's
    stored = {new: old for old, new in renamed.items()}
    file_cols = None if cols is None else [stored.get(c, c) for c in cols]
    tables = []
    for s in states:
        if s.done:
            file = chunk_paths(root, s.id)[0]
            if cols is not None and not tables:  # checked against the first chunk (all share one schema)
                names = [renamed.get(n, n) for n in pq.read_schema(file).names]
                unknown = [c for c in cols if c not in names]
                if unknown:
                    raise ValueError(f"columns {unknown} are not in dataset {str(root)!r}: allowed {', '.join(names)}")
            # ParquetFile reads one file directly; read_table goes through pyarrow.dataset (and its pandas
            # import), which took 4x as long on a 144-chunk dataset.
            with pq.ParquetFile(file) as pf:
                t = pf.read(columns=file_cols).replace_schema_metadata(None)
            tables.append(t.rename_columns([renamed.get(n, n) for n in t.column_names]) if renamed else t)
    if tables:
        table = pa.concat_tables(tables)
    else:  # allow_partial and nothing finished yet
        table = pa.table({})
    table = table.replace_schema_metadata({b"sqgrasp.manifest": canonical_json(manifest).encode("utf-8")})
    if as_pandas:
        return table.to_pandas()
    return table
