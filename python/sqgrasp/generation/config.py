"""What a dataset run is: a sampling protocol (the named ones: paper, fig3, noise) and how every chunk's
grasps are tested (TesterConfig), and the configuration the manifest records for both."""

from __future__ import annotations

import inspect
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Sequence

from .. import dataset as _ds
from .._validate import integer, real
from ..objects import ObjectSpec
from ..sampling import SamplingProtocol, fig3_protocol, noise_protocol, paper_protocol, shape_grid_protocol

__all__ = ["PROTOCOLS", "TesterConfig", "as_protocol", "dataset_config", "hand_file", "make_protocol", "tester_config"]

PROTOCOLS: tuple[str, ...] = ("paper", "fig3", "noise", "shape_grid")
"""Names accepted by make_protocol, `generate(protocol=...)` and `sqgrasp generate --protocol`."""

_OWN_OPTIONS = ("object_material", "contact_threshold")
_NOT_OPTIONS = ("self", "hand", "mesh", "units") + _OWN_OPTIONS
_DEFAULT_OPTIONS = {"compute_volume": True}


# --------------------------------------------------------------------------------------- protocols

def make_protocol(name: str, *, seed: int = 0, shapes: Sequence[tuple[float, float]] | None = None,
                  n_per_position: int | None = None) -> SamplingProtocol:
    """A named protocol of sqgrasp.sampling ('paper', 'fig3', 'noise' or 'shape_grid') with `seed`,
    optionally on other `shapes` ((e1, e2) pairs; 'noise' takes one, 'shape_grid' none: it is its own 10 x 10
    grid) or with another `n_per_position` (not for 'noise', which tests one grasp at each of its positions)."""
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
    if name == "shape_grid":
        if shapes is not None:
            raise ValueError("the shape_grid protocol makes its own shapes (sqgrasp.sampling.shape_grid): "
                             "pass no shapes (or use the paper protocol with yours)")
        return shape_grid_protocol(**kwargs)
    return (paper_protocol if name == "paper" else fig3_protocol)(**kwargs)


def as_protocol(protocol: Any, seed: int | None) -> SamplingProtocol:
    """A SamplingProtocol from a protocol or a protocol name (with `seed`, if given)."""
    if isinstance(protocol, SamplingProtocol):
        return protocol if seed is None else protocol.with_seed(seed)
    if isinstance(protocol, str):
        return make_protocol(protocol, seed=0 if seed is None else seed)
    raise TypeError(f"protocol must be a protocol name ({', '.join(PROTOCOLS)}) or a sqgrasp.sampling.SamplingProtocol, "
                    f"got {type(protocol).__name__}")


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
    dynamics: tuple[tuple[str, Any], ...] | None = None  # DynamicsOptions as sorted pairs; None: no validation

    def tester_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of GraspTester (besides the hand and the mesh)."""
        return {"object_material": self.object_material, "contact_threshold": self.contact_threshold,
                **dict(self.options)}

    def dynamics_options(self) -> Any:
        """The sqgrasp.dynamics.DynamicsOptions every chunk's ok grasps are validated with (None: none)."""
        if self.dynamics is None:
            return None
        from ..dynamics import DynamicsOptions

        return DynamicsOptions(**dict(self.dynamics))


def _tester_option_defaults() -> dict[str, Any]:
    from ..tester import GraspTester

    sig = inspect.signature(GraspTester.__init__)
    return {n: p.default for n, p in sig.parameters.items()
            if n not in _NOT_OPTIONS and p.default is not inspect.Parameter.empty
            and p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}


def tester_config(*, resolution: int = 25, hand: str | os.PathLike[str] = "barrett", object_material: str = "metal",
                  contact_threshold: float = 0.2, tester_options: dict[str, Any] | None = None,
                  validate: Any = None) -> TesterConfig:
    """A validated TesterConfig: the mesh `resolution` (the paper: 25), the hand ('barrett', looked up on each
    worker; another shipped hand's name, recorded as its file; or a hand file), the object material, the
    contact threshold (mm) and further GraspTester options (default compute_volume=True; every other option
    at the tester's default, recorded explicitly). The hand file's SHA-256 is filled in. Building a tester
    for real is left to the first chunk (see `generate`).

    validate : None (the default: no dynamic validation), a protocol name, a sqgrasp.dynamics.DynamicsOptions
        or a dict of its fields (as `GraspTester.test_many(validate=...)`): every chunk's ok grasps are then
        validated in Bullet and the rows gain held, dyn_outcome and dyn_displacement; every option is
        recorded (defaults included)."""
    from ..dynamics import OPTION_NAMES, as_options

    dyn = as_options(validate, "validate")
    dyn = None if dyn is None else dyn.normalized()  # checked first: as_options names the bad value
    dynamics = None if dyn is None else tuple(sorted((n, getattr(dyn, n)) for n in OPTION_NAMES))
    resolution = integer("resolution", resolution, low=4, high=4096)
    if isinstance(hand, os.PathLike):
        hand = os.fspath(hand)
    if not isinstance(hand, str):
        raise TypeError(f"hand must be 'barrett' or a hand file path, got {type(hand).__name__} {hand!r}")
    if hand != "barrett":
        from ..hand import _hand_files

        p = _hand_files().get(hand, Path(hand))  # another shipped hand by name: its hand file
        if not p.is_file():
            raise ValueError(f"hand = {hand!r} is neither a shipped hand ({', '.join(sorted(_hand_files()))}) "
                             "nor an existing hand file")
        hand = str(p.resolve())
    if not isinstance(object_material, str):
        raise TypeError(f"object_material must be a material name (str), got {type(object_material).__name__}")
    from ..tester import MATERIALS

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
    sha = _ds.file_sha256(hand_file(hand))
    return TesterConfig(resolution, hand, sha, object_material, contact_threshold, tuple(sorted(opts.items())),
                        dynamics)


def hand_file(spec: str) -> str:
    """The hand file a TesterConfig's `hand` names ('barrett': sqgrasp.hand.barrett_file())."""
    if spec == "barrett":
        from ..hand import barrett_file

        return str(barrett_file())
    return spec


def dataset_config(protocol: SamplingProtocol, config: TesterConfig, hand: Any) -> dict[str, Any]:
    """The configuration a dataset of `protocol` tested with `config` records in its manifest (everything
    that decides its rows), as JSON reads it back; `hand` is the loaded hand (its names are recorded)."""
    from .. import __version__
    from ..features import FEATURE_LAYOUT, FEATURE_NAMES
    from ..tester import STATUS_NAMES

    cfg = {
        "protocol": {
            "name": protocol.name,
            # (e1, e2) pairs as before (so existing datasets resume); other objects as their spec's JSON
            "shapes": [s.to_json() if isinstance(s, ObjectSpec) else list(s) for s in protocol.shapes],
            "positions": protocol.positions.tolist(),
            "n_per_position": protocol.n_per_position,
            "roll_range": list(protocol.roll_range),
            "spread_range": list(protocol.spread_range),
            "extent": protocol.extent,
            # recorded only when set, so the manifests (and hashes) of every other protocol stay as they were
            **({"shared_grasps": True} if protocol.shared_grasps else {}),
        },
        "seed": protocol.seed,
        "mesh": {"kind": "superquadric", "resolution": config.resolution},
        "hand": {"file": os.path.basename(hand_file(config.hand)), "sha256": config.hand_sha256,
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
    if config.dynamics is not None:  # only then: a dataset without validation keeps its configuration and digest
        cfg["dynamics"] = dict(config.dynamics)
    return json.loads(json.dumps(cfg, allow_nan=False))  # tuples -> lists, exactly as read back
