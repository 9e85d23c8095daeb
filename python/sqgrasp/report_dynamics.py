"""The report's "Does the grasp hold?" section (issue 20): the paper's grasps validated dynamically in
Bullet, the first answer to "how good a proxy is the paper's quality?".

`grasps` of the paper's 14,400 (`sqgrasp.paper_protocol().sample()`, drawn with `seed`; all of them in
the full report) are tested with the Barrett on their shapes' meshes and the ok ones validated with
`protocol` at its defaults (`GraspTester.test_many(validate=...)`): the held rate overall and per epsilon
bin (`sqgrasp.dynamics.held_by_epsilon`), the point-biserial correlation of epsilon with holding, how
many force-closure grasps fail and how many zero-epsilon grasps hold, and one picture (a strip from
`sqgrasp.viz.render_validation`) of each typical case: the force-closure grasp of median epsilon among
those that fail, the zero-epsilon grasp that holds with the smallest final displacement, and the held
grasp of the highest epsilon. benchmarks/bench_dynamics.py measures the same with timings and the
sensitivity to the time step, iterations and friction (README, "Dynamic validation").

It is computed by the run, not read from benchmarks/results: a report describes what its own build does.
"""

from __future__ import annotations

import html
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import integer

__all__ = ["DynamicsSectionConfig", "dynamics_html", "dynamics_section"]

CASES: tuple[tuple[str, str], ...] = (
    ("fc_fails", "force closure, yet it fails"), ("zero_holds", "epsilon 0, yet it holds"),
    ("best_holds", "the highest epsilon: it holds"))
"""The typical cases pictured: key and caption."""


@dataclass(frozen=True)
class DynamicsSectionConfig:
    """Sizes of the section: `grasps` drawn from the paper's 14,400 (seed `seed`) and the `protocol`."""

    grasps: int
    seed: int = 0
    protocol: str = "six_axis"

    def __post_init__(self) -> None:
        from .dynamics import PROTOCOLS

        integer("grasps", self.grasps, low=1, high=14_400)
        integer("seed", self.seed, low=0, high=2**32 - 1)
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"protocol = {self.protocol!r} is not a protocol: allowed {', '.join(PROTOCOLS)}")

    @staticmethod
    def full() -> DynamicsSectionConfig:
        """Every one of the paper's grasps (about 2 minutes on 2 cores: 122 s measured, 2026-12-22)."""
        return DynamicsSectionConfig(14_400)

    @staticmethod
    def quick() -> DynamicsSectionConfig:
        """180 grasps, 20 a shape: seconds."""
        return DynamicsSectionConfig(180)


def dynamics_section(root: str | os.PathLike[str] | None = None, *, config: DynamicsSectionConfig | None = None,
                     threads: int | None = None) -> dict[str, Any]:
    """Validate the configured sample of the paper's grasps and summarise it (a JSON-ready dict); with
    `root`, the typical cases' strips are written there (`dynamics_<case>.png`, under "figures")."""
    from .dynamics import OUTCOME_NAMES, epsilon_as_proxy
    from .hand import barrett_hand
    from .sampling import paper_protocol
    from .shapes import Superquadric
    from .tester import GraspTester

    cfg = config if config is not None else DynamicsSectionConfig.quick()
    if not isinstance(cfg, DynamicsSectionConfig):
        raise TypeError(f"config must be a DynamicsSectionConfig, got {type(cfg).__name__}")
    t0 = time.perf_counter()
    gs = paper_protocol().sample()
    pick = np.sort(np.random.default_rng(cfg.seed).choice(len(gs), size=cfg.grasps, replace=False))
    hand = barrett_hand()
    quality, held, ok, outcome, where = [], [], [], [], []
    testers, batches = {}, {}
    for e1, e2 in sorted({(float(gs.e1[i]), float(gs.e2[i])) for i in pick}):
        idx = pick[(gs.e1[pick] == e1) & (gs.e2[pick] == e2)]
        tester = GraspTester(hand, Superquadric(e1, e2).mesh(), compute_volume=False)
        b = tester.test_many(gs.points[idx], gs.normals[idx], gs.roll[idx], gs.spread[idx], threads=threads,
                             validate=cfg.protocol)
        testers[(e1, e2)], batches[(e1, e2)] = tester, b
        quality.append(b.quality)
        held.append(np.asarray(b.held, dtype=bool))
        ok.append(b.status == 0)
        outcome.append(b.dynamics.outcome)
        where += [((e1, e2), k) for k in range(len(idx))]
    q, h, v, o = (np.concatenate(x) for x in (quality, held, ok, outcome))
    section: dict[str, Any] = {
        "config": asdict(cfg), "grasps": int(len(q)), "validated": int(v.sum()), "held": int(h.sum()),
        "held_rate": float(h[v].mean()) if v.any() else None,
        "outcomes": {name: int(np.sum(o == k)) for k, name in enumerate(OUTCOME_NAMES)},
        **epsilon_as_proxy(q, h, v)}
    cases = _typical_cases(q, h, v, np.concatenate([batches[s].dyn_displacement for s in batches]))
    section["cases"] = {key: None if i is None else {"shape": list(where[i][0]), "quality": float(q[i]),
                                                     "outcome": OUTCOME_NAMES[int(o[i])]}
                        for key, i in cases.items()}
    if root is not None:
        section["figures"] = _pictures(Path(root), cases, where, testers, batches, cfg.protocol)
    section["time_s"] = time.perf_counter() - t0
    return section


def _typical_cases(q: np.ndarray, h: np.ndarray, v: np.ndarray, disp: np.ndarray) -> dict[str, int | None]:
    """Row of each pictured case (None when the sample has none): see the module docstring."""
    out: dict[str, int | None] = {}
    fails = np.nonzero(v & (q > 0) & ~h)[0]
    out["fc_fails"] = int(fails[np.argsort(q[fails], kind="stable")[len(fails) // 2]]) if len(fails) else None
    zero = np.nonzero(v & (q == 0) & h)[0]
    out["zero_holds"] = int(zero[np.argmin(disp[zero])]) if len(zero) else None
    good = np.nonzero(v & h)[0]
    out["best_holds"] = int(good[np.argmax(q[good])]) if len(good) else None
    return out


def _pictures(root: Path, cases: dict[str, int | None], where: list[tuple[tuple[float, float], int]],
              testers: dict[Any, Any], batches: dict[Any, Any], protocol: str) -> dict[str, str]:
    """One strip per case present: dynamics_<case>.png."""
    from .dynamics import trajectory
    from .viz import render_validation

    files: dict[str, str] = {}
    captions = dict(CASES)
    for key, i in cases.items():
        if i is None:
            continue
        shape, k = where[i]
        b = batches[shape]
        t = trajectory(testers[shape], b, k, protocol=protocol)
        name = f"dynamics_{key}.png"
        render_validation(t, root / name, frames=5, width=180, height=180,
                          title=f"{captions[key]}: ({shape[0]:g}, {shape[1]:g}), epsilon {b.quality[k]:.3f}, "
                                f"{t.result.outcome_names[0]}")
        files[key] = name
    return files


def dynamics_html(section: dict[str, Any] | None) -> str:
    """The section as HTML (empty without a section: an older results.json)."""
    if not section:
        return ""
    cfg = section["config"]
    def percent(x: float | None) -> str:
        return "-" if x is None else f"{100 * x:.1f} %"

    rows = "\n".join(f"<tr><td>{html.escape(r['bin'])}</td><td>{r['grasps']}</td><td>{r['held']}</td>"
                     f"<td>{percent(r['rate'])}</td></tr>" for r in section["by_epsilon"])
    rate = percent(section["held_rate"])
    corr = "n/a" if section["correlation"] is None else f"{section['correlation']:.2f}"
    figs = section.get("figures") or {}
    captions = dict(CASES)
    pics = "".join(f'<figure><img src="{html.escape(f)}" alt="{html.escape(k)}"><figcaption>'
                   f"{html.escape(captions.get(k, k))}</figcaption></figure>" for k, f in figs.items())
    outcomes = ", ".join(f"{html.escape(k)} {n}" for k, n in section["outcomes"].items() if n)
    return (f"<h2>Does the grasp hold? Dynamic validation in Bullet (issue 20)</h2><p>Epsilon is a static, "
            f"kinematic proxy. {section['grasps']:,} of the paper's 14,400 grasps (seed {cfg['seed']}), each "
            f"tested kinematically and, where it ended ok, validated with the <code>{html.escape(cfg['protocol'])}"
            f"</code> protocol (<code>tester.validate</code>: the fingers squeeze with a limited torque, then the "
            f"object's weight pulls along each world axis in turn; slipped beyond 20 mm or 30 deg relative to the "
            f"palm): <b>{rate} hold</b> ({section['held']:,} of {section['validated']:,}; {outcomes}). "
            f"{section['force_closure_failed']:,} of the {section['force_closure']:,} force-closure grasps fail and "
            f"{section['zero_epsilon_held']:,} of the {section['zero_epsilon']:,} zero-epsilon grasps hold; the "
            f"point-biserial correlation of epsilon with holding is {corr}.</p>"
            f"<table><tr><th>epsilon</th><th>grasps</th><th>held</th><th>rate</th></tr>\n{rows}</table>"
            f"<p>Typical cases, the object relative to the palm over the run:</p>{pics}")
