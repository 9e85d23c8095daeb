"""`sqgrasp validate`: random grasps on a superquadric or a mesh, tested kinematically and the ok ones
validated dynamically in Bullet (sqgrasp.dynamics); prints how many hold, overall and by epsilon."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


def _check(args: argparse.Namespace) -> None:
    """Every flag's range, before anything is loaded or tested (ValueError naming the flag)."""
    if args.shape is not None:
        for e in args.shape:
            if not 0.0 < e <= 2.0:
                raise ValueError(f"--shape {args.shape[0]:g} {args.shape[1]:g} is out of range: allowed 0 < E1, E2 <= 2")
        if args.units is not None:
            raise ValueError("--units is only used with --mesh (a superquadric is in mm)")
    if not 1 <= args.grasps <= 10**6:
        raise ValueError(f"--grasps {args.grasps} is out of range: allowed 1 to 1,000,000")
    if not 0 <= args.seed < 2**32:
        raise ValueError(f"--seed {args.seed} is out of range: allowed 0 to 2**32 - 1")
    if args.threads is not None and not 1 <= args.threads <= 1024:
        raise ValueError(f"--threads {args.threads} is out of range: allowed 1 to 1024 (default: every core)")
    if not 4 <= args.resolution <= 4096:
        raise ValueError(f"--resolution {args.resolution} is out of range: allowed 4 to 4096")
    from ..dynamics import PROTOCOLS

    if args.protocol not in PROTOCOLS:
        raise ValueError(f"--protocol {args.protocol!r} is not a protocol: allowed {', '.join(PROTOCOLS)}")


def _object(args: argparse.Namespace) -> tuple[Any, Any, str]:
    """(tester, the object grasps are sampled on, its description) for --shape or --mesh."""
    import warnings

    from ..tester import GraspTester
    from .object_commands import hand_from_arg

    hand = hand_from_arg(args.hand)
    if args.shape is not None:
        from ..objects import MeshObject
        from ..shapes import Superquadric

        sq = Superquadric(*args.shape)
        tester = GraspTester.for_object(hand, sq, args.resolution, object_material=args.material)
        # grasps start uniformly on the surface of the mesh the tester grasps
        return tester, MeshObject(sq.mesh(args.resolution)), f"superquadric ({args.shape[0]:g}, {args.shape[1]:g})"
    from ..loading import load_mesh

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        obj = load_mesh(args.mesh, units=args.units)
        tester = GraspTester(hand, obj, object_material=args.material)
    for w in caught:
        print(f"sqgrasp validate: warning: {w.message}", file=sys.stderr)
    return tester, obj, str(args.mesh)


def cmd_validate(args: argparse.Namespace) -> int:
    """`sqgrasp validate`: N random grasps tested, the ok ones validated; counts, held rates by epsilon."""
    import json

    import numpy as np

    from ..dynamics import OUTCOME_NAMES, epsilon_as_proxy
    from ..tester import STATUS_NAMES
    from .object_commands import random_grasps

    _check(args)
    tester, obj, name = _object(args)
    points, normals, rolls, spreads = random_grasps(obj, args.grasps, args.seed)
    t0 = time.perf_counter()
    batch = tester.test_many(points, normals, rolls, spreads, threads=args.threads, validate=args.protocol)
    seconds = time.perf_counter() - t0
    ok = batch.status == 0
    held = np.asarray(batch.held, dtype=bool)
    n_ok, n_held = int(ok.sum()), int(held.sum())
    proxy = epsilon_as_proxy(batch.quality, held, ok)  # a grasp that is not ok has epsilon 0
    info = {
        "object": name, "hand": args.hand, "protocol": args.protocol, "grasps": args.grasps, "seed": args.seed,
        "status": {s: int(np.count_nonzero(batch.status == i)) for i, s in enumerate(STATUS_NAMES)},
        "force_closure": proxy["force_closure"], "validated": n_ok, "held": n_held,
        "held_rate": n_held / n_ok if n_ok else None,
        "outcomes": {o: int(np.count_nonzero(batch.dyn_outcome == o)) for o in OUTCOME_NAMES},
        **{k: proxy[k] for k in ("force_closure_failed", "zero_epsilon_held", "by_epsilon")},
        "mass_kg": float(batch.dynamics.mass), "seconds": round(seconds, 3)}
    if args.json:
        print(json.dumps(info, indent=1))
        return 0
    rate = "n/a" if info["held_rate"] is None else f"{100 * info['held_rate']:.1f} %"
    print(f"{name}, {args.hand}: {args.grasps} grasps (seed {args.seed}), {n_ok} ok, force closure {info['force_closure']}; "
          f"protocol {args.protocol}, object {info['mass_kg']:.3f} kg")
    print(f"held {n_held} of {n_ok} validated ({rate}); " +
          ", ".join(f"{k} {v}" for k, v in info["outcomes"].items() if v and k != "not_run"))
    print(f"force-closure grasps that fail: {info['force_closure_failed']}; zero-epsilon grasps that hold: "
          f"{info['zero_epsilon_held']}")
    print(f"{'epsilon':>9} {'grasps':>7} {'held':>6} {'rate':>7}")
    for row in info["by_epsilon"]:
        r = "-" if row["rate"] is None else f"{100 * row['rate']:.1f} %"
        print(f"{row['bin']:>9} {row['grasps']:7d} {row['held']:6d} {r:>7}")
    print(f"({seconds:.1f} s)")
    return 0
