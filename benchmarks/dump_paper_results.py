"""Dump the paper dataset's 14,400 grasps (`sqgrasp.paper_protocol()`, seed 0, the nine training shapes at
mesh resolution 25) with epsilon and volume, so that a change to the contact reduction or the quality can
be checked against the build before it: status, links in contact, every contact, epsilon and volume.

    .venv/bin/python benchmarks/dump_paper_results.py /tmp/before.npz
    ... change, rebuild ...
    .venv/bin/python benchmarks/dump_paper_results.py /tmp/after.npz --compare /tmp/before.npz

--compare prints how many grasps differ in each quantity and the largest differences; it exits 1 when
any discrete outcome (status, links, number of contacts) differs or a continuous one differs by more
than 1e-9 (contacts: 1e-9 mm; epsilon and volume: relative 1e-9).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import sqgrasp
from sqgrasp import Superquadric


# Keys of dumps written before the hand's parts were called links.
LEGACY_KEYS = {"bodies_in_contact": "link_mask", "contact_body": "contact_link"}


def run(threads: int = 2) -> dict:
    hand = sqgrasp.barrett_hand()
    gs = sqgrasp.paper_protocol().sample()
    cols: dict[str, list] = {k: [] for k in ("index", "status", "link_mask", "num_contacts", "quality",
                                             "volume")}
    con: dict[str, list] = {k: [] for k in ("grasp", "link", "position", "normal", "gap")}
    for e1, e2 in sqgrasp.paper_training_set():
        idx = np.nonzero((gs.e1 == e1) & (gs.e2 == e2))[0]
        t = sqgrasp.GraspTester(hand, Superquadric(e1, e2).mesh(25))
        out = t._core.test_many(np.ascontiguousarray(gs.points[idx]), np.ascontiguousarray(gs.normals[idx]),
                                np.ascontiguousarray(gs.roll[idx]), np.ascontiguousarray(gs.spread[idx]), threads, True)
        cols["index"].append(idx)
        for k in ("status", "link_mask", "num_contacts", "quality", "volume"):
            cols[k].append(np.asarray(out[k]))
        c = out["contacts"]
        con["grasp"].append(idx[np.asarray(c["grasp"])])
        for k in ("link", "position", "normal", "gap"):
            con[k].append(np.asarray(c[k]))
    res = {k: np.concatenate(v) for k, v in cols.items()}
    res.update({"contact_" + k: np.concatenate(v) for k, v in con.items()})
    return res


def compare(new: dict, old: dict) -> bool:
    """Prints the differences; True when the two dumps are the same (discrete equal, continuous to 1e-9)."""
    same = True
    if not np.array_equal(new["index"], old["index"]):
        print("the grasp sets differ")
        return False
    for k in ("status", "link_mask", "num_contacts"):
        bad = np.nonzero(new[k] != old[k])[0]
        print(f"{k:>18}: {len(bad)} of {len(new[k])} grasps differ" + (f" (first {new['index'][bad[:10]].tolist()})"
                                                                       if len(bad) else ""))
        same &= len(bad) == 0
    for k in ("quality", "volume"):
        d = np.abs(new[k] - old[k])
        rel = d / np.maximum(np.abs(old[k]), 1e-300)
        bad = np.nonzero(d > 1e-9 * np.maximum(1.0, np.abs(old[k])))[0]
        print(f"{k:>18}: {len(bad)} grasps differ by more than 1e-9 relative; largest |diff| {d.max():.3g} "
              f"(relative {rel[old[k] != 0].max() if np.any(old[k] != 0) else 0:.3g}); exactly equal: "
              f"{int(np.sum(new[k] == old[k]))}")
        same &= len(bad) == 0
    if len(new["contact_grasp"]) == len(old["contact_grasp"]) and np.array_equal(new["contact_grasp"],
                                                                                 old["contact_grasp"]):
        for k in ("link", "position", "normal", "gap"):
            d = np.abs(np.asarray(new["contact_" + k], float) - np.asarray(old["contact_" + k], float))
            print(f"{'contact ' + k:>18}: largest |diff| {d.max() if d.size else 0.0:.3g}")
            same &= bool(d.size == 0 or d.max() <= 1e-9)
    else:
        print(f"{'contacts':>18}: {len(new['contact_grasp'])} now, {len(old['contact_grasp'])} before (sets differ)")
        same = False
    return same


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="the .npz file to write")
    ap.add_argument("--compare", help="an earlier dump to compare with")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    res = run(args.threads)
    np.savez_compressed(args.out, **res)
    print(f"{len(res['status'])} grasps, {len(res['contact_grasp'])} contacts -> {args.out} "
          f"({time.perf_counter() - t0:.1f} s)")
    if args.compare:
        sys.exit(0 if compare(res, {LEGACY_KEYS.get(k, k): v for k, v in np.load(args.compare).items()}) else 1)


if __name__ == "__main__":
    main()
