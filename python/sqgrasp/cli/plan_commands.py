"""`sqgrasp plan`: a trained model's grasps for a shape, or the best grasp of any object (sqgrasp.plan)."""

from __future__ import annotations

import argparse
import sys

from ._paths import output_file


def cmd_plan(args: argparse.Namespace) -> int:
    """`sqgrasp plan`: a model's planned grasps for a shape (re-simulated with --simulate), or sqgrasp.plan on
    --mesh/--cloud."""
    import json

    import numpy as np

    from ..learn import load_model
    from ..planner import plan_and_test, plan_grasps

    if args.mesh is not None or args.cloud is not None:
        return cmd_plan_object(args)
    if args.model is None or args.e1 is None or args.e2 is None:
        raise ValueError("plan needs MODEL --e1 E1 --e2 E2 (a shape for a trained model), or --mesh FILE or "
                         "--cloud FILE (any object)")
    try:
        model = load_model(args.model)  # its header is checked before the pickle is read
    except FileNotFoundError as exc:
        raise ValueError(str(exc)) from None
    rows = []
    if args.simulate:
        try:
            res = plan_and_test(model, args.e1, args.e2, candidates=args.candidates)
        except ImportError as exc:
            raise ValueError(f"--simulate: {exc}") from None
        chosen = res.grasp
        for c in res.candidates:
            rows.append((c.grasp, c.simulated_quality, c.status))
    else:
        grasps = plan_grasps(model, args.e1, args.e2, args.candidates)
        chosen = grasps[0]
        rows = [(g, None, None) for g in grasps]
    out = []
    for g, sim, status in rows:
        out.append({"eta_deg": float(np.degrees(g.eta)), "omega_deg": float(np.degrees(g.omega)),
                    "roll_deg": float(np.degrees(g.roll)), "spread_deg": float(np.degrees(g.spread)), "point_mm": g.point.tolist(), "normal": g.normal.tolist(),
                    "predicted_quality": g.predicted_quality, "simulated_quality": sim,
                    "status": None if status is None else str(status), "iterations": g.iterations,
                    "chosen": g is chosen})
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"shape e1={args.e1:g} e2={args.e2:g}: {len(out)} candidate(s)")
    print(f"{'eta':>7} {'omega':>7} {'roll':>7} {'spread':>7} (deg) {'predicted':>10} {'simulated':>10}  point (mm)")
    for r in out:
        sim = "-" if r["simulated_quality"] is None else f"{r['simulated_quality']:.4f}"
        p = ", ".join(f"{v:.1f}" for v in r["point_mm"])
        print(f"{r['eta_deg']:7.1f} {r['omega_deg']:7.1f} {r['roll_deg']:7.1f} {r['spread_deg']:7.1f}       "
              f"{r['predicted_quality']:10.4f} {sim:>10}  ({p}){'  <- chosen' if r['chosen'] else ''}")
    return 0


def cmd_plan_object(args: argparse.Namespace) -> int:
    """`sqgrasp plan --mesh FILE | --cloud FILE`: sqgrasp.plan on any object, the grasp printed (and drawn)."""
    import json
    import math
    import warnings

    import numpy as np

    from ..planning import plan

    if args.mesh is not None and args.cloud is not None:
        raise ValueError("give one of --mesh FILE and --cloud FILE, not both")
    if args.e1 is not None or args.e2 is not None:
        raise ValueError("--e1/--e2 name a shape for a model; with --mesh or --cloud the object is the shape")
    if args.png:
        output_file(args.png, "--png")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if args.mesh is not None:
            from ..loading import load_mesh

            obj = load_mesh(args.mesh, units=args.units)
        else:
            from ..points import load_points

            obj = load_points(args.cloud, units=args.units or "mm")
        model = None
        if args.model is not None:
            from ..learn import load_model

            try:
                model = load_model(args.model)
            except FileNotFoundError as exc:
                raise ValueError(str(exc)) from None
        from .object_commands import hand_from_arg

        g = plan(obj, hand_from_arg(args.hand), strategy=args.strategy, budget=args.budget, seed=args.seed,
                 model=model)
    for w in caught:
        print(f"sqgrasp plan: warning: {w.message}", file=sys.stderr)
    info = {"object": str(args.mesh or args.cloud), "hand": g.tester.hand.name, "strategy": g.strategy, "simulations": g.simulations,
            "simulated_quality": g.simulated_quality, "predicted_quality": g.predicted_quality, "status": g.status,
            "point_mm": g.point.round(3).tolist(), "normal": g.normal.round(6).tolist(),
            "roll_deg": round(math.degrees(g.roll), 3),
            "spread_deg": round(math.degrees(g.spread), 3) if "spread" in g.tester.hand.dof_names else None,
            "links_in_contact": list(g.result.links_in_contact), "time_s": round(g.timings["total_s"], 3),
            "prior": g.candidates[0]["prior"] if g.candidates else None,
            "fit": None if g.fit is None else {"e1": g.fit.shape.e1, "e2": g.fit.shape.e2,
                                               "semi_axes_mm": np.round(g.fit.shape.semi_axes, 2).tolist(),
                                               "residual_mm": g.fit.residual}}
    if args.png:
        from ..viz import render_grasp

        render_grasp(g.result, args.png, title=f"{g.strategy}, {g.simulations} simulations: epsilon "
                                               f"{g.simulated_quality:.3f}")
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    if g.fit is not None:
        f = info["fit"]
        print(f"fitted superquadric: e1 {f['e1']:.3f} e2 {f['e2']:.3f} semi-axes {f['semi_axes_mm']} mm "
              f"(residual {f['residual_mm']:.2f} mm)")
    if info["prior"] == "geometry":
        print(f"learned prior: the geometry prior on the mesh itself ({len(g.candidates)} seeds, the search screened)")
    pred = "" if g.predicted_quality is None else f", predicted {g.predicted_quality:.4f}"
    print(f"{info['object']}: {g.strategy}, {g.simulations} simulations, {info['time_s']} s: epsilon "
          f"{g.simulated_quality:.4f}{pred} ({g.status}; {', '.join(info['links_in_contact'])})")
    spread = "" if info["spread_deg"] is None else f", spread {info['spread_deg']:.1f} deg"
    print(f"  point {info['point_mm']} mm, normal {info['normal']}, roll {info['roll_deg']:.1f} deg{spread}")
    if args.png:
        print(f"wrote {args.png}")
    return 0
