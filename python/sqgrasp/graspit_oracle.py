"""GraspIt! 4.0's own results on 360 reference grasps (the files shipped in sqgrasp/data/graspit_oracle,
see its PROVENANCE.md) and sqgrasp's tester run on the same grasps: force closure, epsilon, links in
contact, final DOF values, contacts and time per grasp, shape by shape."""

from __future__ import annotations

import csv
import os
import time
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._validate import integer

__all__ = ["ORACLE_LINK", "compare_graspit", "graspit_rows", "oracle_dir"]

ORACLE_LINK = {"palm": "palm", "c0l0": "finger1_knuckle", "c0l1": "finger1_proximal", "c0l2": "finger1_distal",
               "c1l0": "finger2_knuckle", "c1l1": "finger2_proximal", "c1l2": "finger2_distal",
               "c2l0": "thumb_proximal", "c2l1": "thumb_distal"}
"""GraspIt!'s chain/link names (grasps.csv `contact_links`) -> sqgrasp's Barrett link names."""


def oracle_dir() -> Path:
    """The folder of GraspIt!'s reference results shipped with the package (grasps.csv, the two meshes)."""
    return Path(__file__).resolve().parent / "data" / "graspit_oracle"


def compare_graspit(oracle: str | os.PathLike[str] | None = None, *, threads: int = 1) -> dict[str, Any]:
    """Run GraspIt! 4.0's reference grasps (`oracle`/grasps.csv on the meshes `oracle`/<shape>.off; default:
    the copy shipped in sqgrasp/data/graspit_oracle) through sqgrasp's tester and compare them shape by
    shape: force closure, epsilon, links in contact, final DOFs (deg), contacts and time per grasp."""
    from .hand import barrett_hand
    from .tester import GraspTester

    if oracle is not None and not isinstance(oracle, (str, os.PathLike)):
        raise TypeError(f"oracle must be a folder path (str or os.PathLike) or None, got {type(oracle).__name__}")
    root = oracle_dir() if oracle is None else Path(oracle)
    if not (root / "grasps.csv").is_file():
        raise ValueError(f"oracle = {str(root)!r} holds no grasps.csv: allowed a folder laid out as "
                         f"{str(oracle_dir())!r}")
    threads = integer("threads", threads, low=1, high=1024)
    with open(root / "grasps.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    hand = barrett_hand()
    names = hand.link_names
    out: dict[str, Any] = {}
    shapes = {r["shape"]: (-float(r["e2"]), -float(r["e1"])) for r in rows}  # the sphere first
    for shape in sorted(shapes, key=lambda k: (shapes[k], k)):
        rs = [r for r in rows if r["shape"] == shape]
        mesh_file = root / f"{shape}.off"
        if not mesh_file.is_file():
            raise ValueError(f"oracle = {str(root)!r} lacks {mesh_file.name}, the mesh of shape {shape!r}")
        tester = GraspTester(hand, mesh_file, object_material="metal")

        def f(k: str, rs: list[dict[str, str]] = rs) -> np.ndarray:
            return np.array([float(r[k]) for r in rs])

        pts = np.column_stack([f("surf_x"), f("surf_y"), f("surf_z")])
        nrm = np.column_stack([f("n_x"), f("n_y"), f("n_z")])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        t0 = time.perf_counter()
        b = tester.test_many(pts, nrm, np.radians(f("roll_deg")), np.radians(f("spread_deg")), threads=threads)
        wall = time.perf_counter() - t0
        ours_links = [frozenset(names[i] for i in range(len(names)) if (int(m) >> i) & 1) for m in b.link_mask]
        theirs_links = [frozenset(ORACLE_LINK[x.split(":")[0]] for x in r["contact_links"].split(";") if x) for r in rs]
        eps_g, eps_o = f("epsilon"), b.quality
        fc_g, fc_o = eps_g > 1e-6, eps_o > 1e-6
        dof_g = np.column_stack([f(f"dof{i}_rad") for i in range(4)])
        link_count_o = Counter(x for s in ours_links for x in s)
        link_count_g = Counter(x for s in theirs_links for x in s)
        corr = float(np.corrcoef(eps_g, eps_o)[0, 1]) if eps_o.std() > 0 and eps_g.std() > 0 else float("nan")
        e1, e2 = float(rs[0]["e1"]), float(rs[0]["e2"])
        out[shape] = {
            "e1": e1, "e2": e2, "grasps": len(rs),
            "status": dict(Counter(b.status_names)),
            "force_closure": {"graspit": int(fc_g.sum()), "sqgrasp": int(fc_o.sum()),
                              "agree": float(np.mean(fc_g == fc_o))},
            "epsilon": {"graspit_mean": float(eps_g.mean()), "sqgrasp_mean": float(eps_o.mean()),
                        "pearson": corr, "mean_abs_diff": float(np.abs(eps_g - eps_o).mean())},
            "links_in_contact_same_set": float(np.mean([a == c for a, c in zip(ours_links, theirs_links)])),
            "links_per_grasp": {"graspit": float(np.mean([len(s) for s in theirs_links])),
                                "sqgrasp": float(np.mean([len(s) for s in ours_links]))},
            "link_touch_rate": {k: (link_count_g[k] / len(rs), link_count_o[k] / len(rs)) for k in names},
            "finger_dofs_deg_mean_abs_diff": [float(np.degrees(np.abs(dof_g[:, i] - b.dofs[:, i]).mean()))
                                              for i in range(4)],
            "finger_dofs_deg_mean": {"graspit": np.degrees(dof_g.mean(axis=0)).round(1).tolist(),
                                     "sqgrasp": np.degrees(b.dofs.mean(axis=0)).round(1).tolist()},
            "contacts_per_grasp": {"graspit": float(f("num_contacts").mean()), "sqgrasp": float(b.num_contacts.mean())},
            "time_per_grasp_ms": {"graspit": float(1e3 * f("t_total_s").mean()),
                                  "sqgrasp": float(1e3 * wall / max(len(rs), 1)), "sqgrasp_threads": threads},
        }
    return out


def graspit_rows(results: dict[str, Any]) -> tuple[list[str], list[tuple[str, ...]]]:
    """The sqgrasp-against-GraspIt! table: (column headers, rows), one column per oracle shape."""
    g = (results.get("graspit") or {}).get("shapes") or {}
    shapes = list(g)
    head = [f"({g[s]['e1']:.1f}, {g[s]['e2']:.1f}){' sphere' if (g[s]['e1'], g[s]['e2']) == (1.0, 1.0) else ''}, "
            f"{g[s]['grasps']} grasps" for s in shapes]

    def row(label: str, fmt: Callable[[dict[str, Any]], str]) -> tuple[str, ...]:
        return (label, *[fmt(g[s]) for s in shapes])

    rows = [
        row("force closure: GraspIt! / sqgrasp / agreement",
            lambda v: f"{v['force_closure']['graspit']} / {v['force_closure']['sqgrasp']} / "
                      f"{100 * v['force_closure']['agree']:.0f} %"),
        row("mean epsilon: GraspIt! / sqgrasp",
            lambda v: f"{v['epsilon']['graspit_mean']:.3f} / {v['epsilon']['sqgrasp_mean']:.3f}"),
        row("epsilon correlation (Pearson)", lambda v: f"{v['epsilon']['pearson']:.2f}"),
        row("same set of links in contact", lambda v: f"{100 * v['links_in_contact_same_set']:.0f} %"),
        row("mean final DOFs (spread, f1, f2, thumb), deg: GraspIt! / sqgrasp",
            lambda v: f"{', '.join(f'{x:.1f}' for x in v['finger_dofs_deg_mean']['graspit'])} / "
                      f"{', '.join(f'{x:.1f}' for x in v['finger_dofs_deg_mean']['sqgrasp'])}"),
        row("contacts per grasp: GraspIt! / sqgrasp",
            lambda v: f"{v['contacts_per_grasp']['graspit']:.2f} / {v['contacts_per_grasp']['sqgrasp']:.2f}"),
        row("time per grasp, 1 thread: GraspIt! / sqgrasp",
            lambda v: f"{v['time_per_grasp_ms']['graspit']:.1f} ms / {v['time_per_grasp_ms']['sqgrasp']:.2f} ms"),
    ]
    return head, rows
