"""Run GraspIt! 4.0's 360 reference grasps through sqgrasp's tester and compare, per shape: force closure,
epsilon, links in contact, final DOF values, contacts and time per grasp (sqgrasp.graspit_oracle.compare_graspit).

The oracle files ship with the package (python/sqgrasp/data/graspit_oracle, with PROVENANCE.md); --oracle
points at another folder laid out the same way (grasps.csv and <shape>.off).

    .venv/bin/python scripts/compare_graspit.py [--oracle DIR] [--threads N] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sqgrasp.graspit_oracle import compare_graspit, graspit_rows, oracle_dir


def main(argv: list[str] | None = None) -> int:
    """Print the comparison as a table and as JSON; write the JSON to --json when given."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--oracle", default=str(oracle_dir()), help="folder with grasps.csv and the .off meshes "
                                                               "(default: the copy shipped with sqgrasp)")
    ap.add_argument("--threads", type=int, default=1, help="tester threads (default 1, as GraspIt!'s timings)")
    ap.add_argument("--json", default=None, help="also write the full comparison to this JSON file")
    a = ap.parse_args(argv)
    res = compare_graspit(Path(a.oracle), threads=a.threads)
    print(json.dumps(res, indent=1))
    head, rows = graspit_rows({"graspit": {"shapes": res}})
    w = max(len(r[0]) for r in rows)
    print(f"\n{'':{w}}  " + "  |  ".join(head))
    for r in rows:
        print(f"{r[0]:{w}}  " + "  |  ".join(r[1:]))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
