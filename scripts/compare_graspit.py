"""Run GraspIt!'s 360 reference grasps (shared/reference/graspit-oracle) through sqgrasp's tester and
compare, per shape: force closure, links in contact, final DOF values and epsilon.

    .venv/bin/python scripts/compare_graspit.py [--oracle ../shared/reference/graspit-oracle] [--json out.json]
"""

from __future__ import annotations

import argparse
import csv
import json
from collections import Counter
from pathlib import Path

import numpy as np

import sqgrasp

ORACLE_LINK = {"palm": "palm", "c0l0": "finger1_knuckle", "c0l1": "finger1_proximal", "c0l2": "finger1_distal",
               "c1l0": "finger2_knuckle", "c1l1": "finger2_proximal", "c1l2": "finger2_distal",
               "c2l0": "thumb_proximal", "c2l1": "thumb_distal"}


def compare(oracle: Path) -> dict:
    rows = list(csv.DictReader(open(oracle / "grasps.csv")))
    hand = sqgrasp.barrett_hand()
    out: dict = {}
    for shape in sorted({r["shape"] for r in rows}):
        rs = [r for r in rows if r["shape"] == shape]
        tester = sqgrasp.GraspTester(hand, oracle / f"{shape}.off", object_material="metal")
        f = lambda k: np.array([float(r[k]) for r in rs])  # noqa: E731
        pts = np.column_stack([f("surf_x"), f("surf_y"), f("surf_z")])
        nrm = np.column_stack([f("n_x"), f("n_y"), f("n_z")])
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        b = tester.test_many(pts, nrm, np.radians(f("roll_deg")), np.radians(f("spread_deg")), threads=1)
        names = hand.link_names
        ours_links = [frozenset(names[i] for i in range(len(names)) if (int(m) >> i) & 1) for m in b.bodies_in_contact]
        theirs_links = [frozenset(ORACLE_LINK[x.split(":")[0]] for x in r["contact_links"].split(";") if x) for r in rs]
        eps_g, eps_o = f("epsilon"), b.quality
        fc_g, fc_o = eps_g > 1e-6, eps_o > 1e-6
        dof_g = np.column_stack([f(f"dof{i}_rad") for i in range(4)])
        link_count_o = Counter(l for s in ours_links for l in s)
        link_count_g = Counter(l for s in theirs_links for l in s)
        corr = float(np.corrcoef(eps_g, eps_o)[0, 1]) if eps_o.std() > 0 and eps_g.std() > 0 else float("nan")
        out[shape] = {
            "grasps": len(rs),
            "status": dict(Counter(b.status_names)),
            "force_closure": {"graspit": int(fc_g.sum()), "sqgrasp": int(fc_o.sum()),
                              "agree": float(np.mean(fc_g == fc_o))},
            "epsilon": {"graspit_mean": float(eps_g.mean()), "sqgrasp_mean": float(eps_o.mean()),
                        "pearson": corr, "mean_abs_diff": float(np.abs(eps_g - eps_o).mean())},
            "links_in_contact_same_set": float(np.mean([a == c for a, c in zip(ours_links, theirs_links)])),
            "links_per_grasp": {"graspit": float(np.mean([len(s) for s in theirs_links])),
                                "sqgrasp": float(np.mean([len(s) for s in ours_links]))},
            "link_touch_rate": {k: (link_count_g[k] / len(rs), link_count_o[k] / len(rs)) for k in names},
            "finger_dofs_deg_mean_abs_diff": [float(np.degrees(np.abs(dof_g[:, i] - b.dofs[:, i]).mean())) for i in range(4)],
            "finger_dofs_deg_mean": {"graspit": np.degrees(dof_g.mean(axis=0)).round(1).tolist(),
                                     "sqgrasp": np.degrees(b.dofs.mean(axis=0)).round(1).tolist()},
            "contacts_per_grasp": {"graspit": float(f("num_contacts").mean()), "sqgrasp": float(b.num_contacts.mean())},
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--oracle", default=str(Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / "graspit-oracle"))
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    res = compare(Path(a.oracle))
    print(json.dumps(res, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
