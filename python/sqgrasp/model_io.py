"""Model files and training tables: `save_model` / `load_model` / `model_info` (a JSON header checked
before anything is unpickled, then the joblib payload; any learner of `sqgrasp.learners`) and `read_grasp_table` (a dataset folder through
its manifest, a Parquet file, or a folder of them, as X and y for training)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.utils.validation import check_is_fitted

from ._validate import finite_array
from .features import FEATURE_LAYOUT, FEATURE_NAMES

__all__ = ["MODEL_FORMAT", "MODEL_FORMAT_VERSION", "load_model", "model_info", "read_grasp_table", "save_model"]

MODEL_FORMAT = "sqgrasp.GraspQualityModel"
"""The marker save_model writes and load_model checks."""
MODEL_FORMAT_VERSION = 1


def _model_class() -> Any:
    from .learn import GraspQualityModel  # learn imports this module: resolved on use

    return GraspQualityModel


def _learner_classes() -> tuple[type, ...]:
    """Every class save_model writes and load_model accepts: the paper's SVR and sqgrasp.learners' others."""
    from .learners import LEARNERS

    return tuple(LEARNERS.values())


def _is_learner(model: Any) -> bool:
    return isinstance(model, _learner_classes())


def _version() -> str:
    from . import __version__

    return __version__


def dataset_hash(*arrays: Any) -> str:
    """'sha256:<hex>' of the arrays' dtypes, shapes and bytes, in order."""
    h = hashlib.sha256()
    for a in arrays:
        arr = np.ascontiguousarray(a)
        h.update(f"{arr.dtype.str}{arr.shape}".encode())
        h.update(arr.tobytes())
    return "sha256:" + h.hexdigest()


# A model file is a short text header, then the joblib (pickle) payload. Unpickling runs code, so the
# header is read and checked first: a file that is not a sqgrasp model, or whose payload was cut or
# changed (its SHA-256 is in the header), is refused before any of it is unpickled. The header also
# lets `model_info` show what a file holds without unpickling it.
_MAGIC = b"sqgrasp-model\n"


def _json_safe(obj: Any) -> Any:
    return json.loads(json.dumps(obj, default=lambda v: v.item() if hasattr(v, "item") else str(v)))


def save_model(model: Any, path: str | os.PathLike[str], metadata: dict[str, Any] | None = None) -> Path:
    """Write a fitted model (the paper's GraspQualityModel or any learner of sqgrasp.learners) with its
    metadata (default: its training_metadata_, if any) to `path`: a JSON header (format, feature layout,
    metadata, the payload's SHA-256; for a learner other than the SVR also its name under "learner"), then
    the model (joblib)."""
    if not _is_learner(model):
        names = ", ".join(c.__name__ for c in _learner_classes())
        raise TypeError(f"model must be a GraspQualityModel or another sqgrasp learner ({names}), got "
                        f"{type(model).__name__}")
    check_is_fitted(model, "svr_" if isinstance(model, _model_class()) else "n_features_in_")
    import io

    import joblib

    meta = dict(getattr(model, "training_metadata_", {}) if metadata is None else metadata)
    meta.setdefault("hyperparameters", model.get_params())
    meta.setdefault("sqgrasp_version", _version())
    layout = meta.setdefault("feature_layout", FEATURE_LAYOUT if model.n_features_in_ == len(FEATURE_NAMES) else None)
    payload = {"format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION, "feature_layout": layout,
               "feature_names": list(FEATURE_NAMES) if layout == FEATURE_LAYOUT else None,
               "metadata": meta, "model": model}
    buf = io.BytesIO()
    joblib.dump(payload, buf)
    body = buf.getvalue()
    header = {"format": MODEL_FORMAT, "format_version": MODEL_FORMAT_VERSION, "feature_layout": layout,
              "payload_sha256": hashlib.sha256(body).hexdigest(), "payload_bytes": len(body),
              "metadata": _json_safe(meta)}
    if not isinstance(model, _model_class()):  # the SVR's header stays as it was
        header["learner"] = type(model).learner_name
    out = Path(path)
    from .dataset import write_atomic

    write_atomic(out, _MAGIC + json.dumps(header, sort_keys=True).encode("utf-8") + b"\n" + body, sync_dir=False)
    return out


def _read_header(p: Path) -> tuple[dict[str, Any], bytes]:
    if not p.is_file():
        raise FileNotFoundError(f"model file {str(p)!r} does not exist")
    data = p.read_bytes()
    if not data.startswith(_MAGIC):
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model (it does not start with the sqgrasp-model "
                         f"header); it was not unpickled")
    end = data.find(b"\n", len(_MAGIC))
    try:
        header = json.loads(data[len(_MAGIC):end].decode("utf-8")) if end > 0 else None
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {str(p)!r} has a damaged header; it was not unpickled")
    if header.get("format_version") != MODEL_FORMAT_VERSION:
        raise ValueError(f"model file {str(p)!r} has format version {header.get('format_version')!r}: allowed "
                         f"{MODEL_FORMAT_VERSION}")
    body = data[end + 1:]
    if len(body) != header.get("payload_bytes") or hashlib.sha256(body).hexdigest() != header.get("payload_sha256"):
        raise ValueError(f"model file {str(p)!r} is damaged: its payload ({len(body)} bytes) does not match the "
                         f"header's size and SHA-256; it was not unpickled")
    return header, body


def model_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What a model file holds (format, feature layout, training metadata), read from its header without
    unpickling anything."""
    return _read_header(Path(path))[0]


def load_model(path: str | os.PathLike[str], feature_layout: str | None = FEATURE_LAYOUT) -> Any:
    """Read a model written by save_model (a GraspQualityModel, or the sqgrasp learner the header names);
    its metadata is in `model.training_metadata_`.

    Model files are pickles, and unpickling runs code: load only files you trust. The header is checked
    first (sqgrasp marker, format version, feature layout, the payload's size and SHA-256), so a file
    that is not a sqgrasp model, or was cut or altered after it was written, is refused before anything
    is unpickled. Raises FileNotFoundError for a missing file and ValueError for a file that is not a
    sqgrasp model, or whose feature layout is not `feature_layout` (None accepts any)."""
    import io

    import joblib

    p = Path(path)
    header, body = _read_header(p)
    if feature_layout is not None and header.get("feature_layout") != feature_layout:
        raise ValueError(f"model file {str(p)!r} has feature layout {header.get('feature_layout')!r}: allowed "
                         f"{feature_layout!r}")
    try:
        payload = joblib.load(io.BytesIO(body))
    except Exception as exc:  # pickled from classes this installation lacks, say
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model: cannot read it ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {str(p)!r} is not a sqgrasp model (no {MODEL_FORMAT!r} marker)")
    model = payload.get("model")
    if not _is_learner(model):
        raise ValueError(f"model file {str(p)!r} holds a {type(model).__name__}, not a GraspQualityModel or "
                         f"another sqgrasp learner")
    if getattr(type(model), "learner_name", "svr") != header.get("learner", "svr"):
        raise ValueError(f"model file {str(p)!r} holds a {type(model).__name__} but its header names learner "
                         f"{header.get('learner', 'svr')!r}")
    layout = payload.get("feature_layout")
    if layout == FEATURE_LAYOUT and getattr(model, "n_features_in_", None) != len(FEATURE_NAMES):
        raise ValueError(f"model file {str(p)!r} claims layout {layout!r} but its model takes "
                         f"{getattr(model, 'n_features_in_', None)} features, not {len(FEATURE_NAMES)}")
    model.training_metadata_ = dict(payload.get("metadata") or {})
    return model


_TABLE_COLUMNS = ("e1", "e2", "eta", "omega", "roll", "spread")


def _grasp_files(p: Path) -> list[Path]:
    """The Parquet files of a folder that is not a sqgrasp dataset: its own *.parquet, never a folder
    below it (a parent of several datasets would mix them, and their duplicated rows would land on
    both sides of a train/test split)."""
    from .dataset import MANIFEST

    nested = sorted(str(m.parent.relative_to(p)) for m in p.rglob(MANIFEST) if m.parent != p)
    if nested:
        listed = ", ".join(nested[:5]) + (", ..." if len(nested) > 5 else "")
        raise ValueError(f"data = {str(p)!r} is not one dataset: it holds {len(nested)} dataset folder(s) ({listed}); "
                         f"pass one of them")
    files = sorted(f for f in p.glob("*.parquet") if f.is_file())
    if not files:
        deeper = sum(1 for f in p.rglob("*.parquet") if f.is_file())
        raise ValueError(f"data folder {str(p)!r} holds no *.parquet file" +
                         (f" ({deeper} in folders below it: pass the folder that holds them)" if deeper else ""))
    return files


def _dataset_table(p: Path) -> Any:
    """A sqgrasp dataset folder read through its manifest: every chunk finished and verified, and no
    Parquet file the manifest does not list (rows copied in from another dataset)."""
    from .dataset import CHUNK_DIR, load_dataset, read_manifest

    manifest = read_manifest(p)
    table = load_dataset(p)  # refuses an unfinished or damaged dataset, naming the chunks
    listed = {f"{c}.parquet" for c in manifest["chunks"]}
    strays = sorted(str(f.relative_to(p)) for f in p.rglob("*.parquet")
                    if f.is_file() and not (f.parent == p / CHUNK_DIR and f.name in listed))
    if strays:
        shown = ", ".join(strays[:5]) + (", ..." if len(strays) > 5 else "")
        raise ValueError(f"dataset {str(p)!r} is mixed: {len(strays)} Parquet file(s) its manifest does not list "
                         f"({shown}); move them out or train on one dataset at a time")
    return table


def read_grasp_table(path: str | os.PathLike[str], extent: float = 180.0) -> tuple[NDArray[np.float64], NDArray[np.float64], str]:
    """Read grasp rows for training: a sqgrasp dataset folder (holding manifest.json; read with
    `load_dataset`, so an unfinished, damaged or mixed dataset is refused with the reason), a single
    Parquet file, or a folder of Parquet files (its own, not those of folders below it). Columns e1, e2,
    eta, omega, roll, spread and quality, plus optionally the features f0..f8 (otherwise computed from the
    angles). Returns (X (N, 9), quality (N,), 'sha256:...' of the rows read)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .dataset import MANIFEST
    from .features import features_from_angles

    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"data must be a path (str or os.PathLike), got {type(path).__name__}")
    p = Path(path)
    if p.is_dir() and (p / MANIFEST).exists():
        table = _dataset_table(p)
    else:
        if p.is_dir():
            files = _grasp_files(p)
        elif p.is_file():
            files = [p]
        else:
            raise FileNotFoundError(f"data path {str(p)!r} does not exist")
        tables = []
        for f in files:
            try:
                tables.append(pq.read_table(f))
            except (pa.ArrowException, OSError) as exc:
                raise ValueError(f"data file {str(f)!r} is not a readable Parquet file: {exc}") from None
        try:
            table = pa.concat_tables(tables, promote_options="default") if len(tables) > 1 else tables[0]
        except pa.ArrowException as exc:
            raise ValueError(f"data files under {str(p)!r} have incompatible columns: {exc}") from None
    names = set(table.column_names)
    if "quality" not in names:
        raise ValueError(f"dataset {str(p)!r} is unlabelled: no 'quality' column (columns: {sorted(names)})")
    if table.num_rows == 0:
        raise ValueError(f"dataset {str(p)!r} is empty: no rows")

    def col(name: str) -> NDArray[np.float64]:
        c = table.column(name)
        if c.null_count:
            raise ValueError(f"dataset {str(p)!r} has {c.null_count} missing value(s) in column {name!r}")
        return np.asarray(c.to_numpy(), dtype=np.float64)

    q = col("quality")
    if np.any(np.isnan(q)):
        raise ValueError(f"dataset {str(p)!r} has {int(np.isnan(q).sum())} unlabelled (NaN quality) row(s)")
    fcols = [f"f{i}" for i in range(len(FEATURE_NAMES))]
    n = table.num_rows
    X = np.full((n, len(FEATURE_NAMES)), np.nan)
    if all(c in names for c in fcols):  # stored features, where every f column is there
        for i, c in enumerate(fcols):
            X[:, i] = np.asarray(table.column(c).to_numpy(zero_copy_only=False), dtype=np.float64)
    todo = np.any(np.isnan(X), axis=1)
    if np.any(todo):
        missing = [c for c in _TABLE_COLUMNS if c not in names]
        if missing:
            raise ValueError(f"dataset {str(p)!r} lacks column(s) {missing} (and the features f0..f8)")
        cols = [col(c)[todo] for c in _TABLE_COLUMNS]
        X[todo] = features_from_angles(*cols, extent=extent)
    X = finite_array("features", X, shape=(None, len(FEATURE_NAMES)))
    q = finite_array("quality", q)
    return X, q, dataset_hash(X, q)


