"""Superquadric recovery (issue 17): accuracy and speed of sqgrasp.fit.superquadric beside a plain
Solina-Bajcsy least-squares fit (scipy), in one run (medians).

Random superquadrics (e1, e2 uniform in [0.1, 2], semi-axes uniform in [10, 100] mm, i.e. axes 20-200 mm,
random pose) x conditions {clean; noise 1 % of the largest extent; 20 % outliers + 1 % noise; one-view
partial (the points a far camera sees from one random direction, no noise)}, 1,000 points each.

Accuracy: the symmetric Chamfer distance between the true and fitted surfaces as a fraction of the true
largest extent (mean of both directions; each distance point-to-plane against the nearest of 20,000
area-spread samples of the other surface with their exact normals, so a perfect fit scores ~0 rather
than the sample spacing); |de1|, |de2| (when the fit's e1 axis is the true one; see `_exponent_errors`);
centre error / extent; the pose and axes error up to the superquadric's symmetries (`_pose_errors`: the
rotation angle and the largest semi-axis error / extent, least over the eight parameterisations of the
same solid). Time: one single-threaded fit per shape at 1,000, 5,000 and 50,000 points (noise 1 %); the
baseline at 1,000 and 5,000.

Several superquadrics (`--composites`, default 20): composite objects of 2-4 random superquadrics, each
part after the first sunk into a random earlier one (`random_composite`), 2,000 points on the union's
outer surface (clean; 1 % noise), decomposed by sqgrasp.fit.superquadrics: the union's Chamfer (as above,
outer surfaces) / extent, how often the number of parts is right, time; and one superquadric fitted to
the same cloud for comparison.

Public recovery code, where it is importable: sage-superquadric (PyPI, Apache-2.0: scipy least squares
on the radial inside-outside residual with a soft-L1 loss, started axis-aligned from the bounding box; fed
the clouds in metres as it expects), a third column. EMS (Liu et al.) is not on PyPI.

Deformations (Solina & Bajcsy): the same random shapes tapered (kx, ky uniform in [-0.6, 0.6]), bent (k
uniform in [0.2, 0.7] of the largest admissible curvature, random alpha) and both, clean and 1 % noise:
sqgrasp.fit with the matching `deformations=` against sqgrasp.fit without (the undeformed model).

    .venv/bin/python benchmarks/bench_fit.py [--shapes 40] [--json out.json]   # ~3 min here (+ composites, deformations)
    .venv/bin/python benchmarks/bench_fit.py --shapes 200                        # the issue's count, ~12 min
    .venv/bin/python benchmarks/bench_fit.py --timing-only
    .venv/bin/python benchmarks/bench_fit.py --composites-only [--composites 40]
    .venv/bin/python benchmarks/bench_fit.py --deformations-only [--deformed-shapes 20]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

import sqgrasp
from sqgrasp.cloud_sampling import sample_composite, sample_superquadric
from sqgrasp.composite import CompositeObject, outside_others, surface_quadrature
from sqgrasp.shapes import Superquadric

CONDITIONS = ("clean", "noise 1%", "20% outliers + noise", "one-view partial")
DEFORMATIONS = ("taper", "bend", "taper+bend")

try:  # public recovery code, a column where it is installed (pip install sage-superquadric)
    from sage_superquadrics.superquadric import fit_superquadric as _sage_fit
except ImportError:
    _sage_fit = None


def random_shape(rng: np.random.Generator) -> Superquadric:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    pose[:3, 3] = rng.uniform(-200.0, 200.0, 3)
    return Superquadric(rng.uniform(0.1, 2.0), rng.uniform(0.1, 2.0), axes=rng.uniform(10.0, 100.0, 3), pose=pose)


def cloud(shape: Superquadric, condition: str, n: int, seed: int) -> np.ndarray:
    if condition == "clean":
        return sample_superquadric(shape, n, seed=seed).points
    if condition == "noise 1%":
        return sample_superquadric(shape, n, noise=0.01, seed=seed).points
    if condition == "20% outliers + noise":
        return sample_superquadric(shape, int(n * 0.8), noise=0.01, outliers=0.2, seed=seed).points
    view = np.random.default_rng(seed).normal(size=3)
    return sample_superquadric(shape, n, view=view, seed=seed).points


def chamfer(truth: Superquadric, fitted: Superquadric, samples: int = 20000) -> float:
    """Symmetric point-to-plane Chamfer distance / the true largest extent."""
    a = sample_superquadric(truth, samples, seed=1)
    b = sample_superquadric(fitted, samples, seed=2)

    def one_way(q: np.ndarray, ref) -> float:
        _, idx = cKDTree(ref.points).query(q)
        return float(np.mean(np.abs(np.einsum("ij,ij->i", q - ref.points[idx], ref.normals[idx]))))

    return 0.5 * (one_way(b.points, a) + one_way(a.points, b)) / truth.extent


def _exponent_errors(truth: Superquadric, fitted: Superquadric) -> tuple[float, float]:
    """|de1|, |de2| where the fitted e1 axis (own z) is the true one (|cos| > 0.9); when the fit put its
    e1 axis on a true x or y axis, e1 and e2 are compared crosswise (that parameterisation describes the
    true solid with the exponents exchanged only approximately, so these count as they are)."""
    zt, rf = truth.pose[:3, 2], fitted.pose[:3, :3]
    if abs(zt @ rf[:, 2]) > 0.9:
        return abs(fitted.e1 - truth.e1), abs(fitted.e2 - truth.e2)
    return abs(fitted.e2 - truth.e1), abs(fitted.e1 - truth.e2)


def _equivalent_frames(shape: Superquadric) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (rotation, semi-axes) pairs that describe exactly the same solid: the half-turns about each own
    axis (signs of two axes flipped), each also with a quarter turn about own z (a1 and a2 exchanged)."""
    r, a = shape.pose[:3, :3], shape.semi_axes
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    out = []
    for signs in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)):
        flipped = r * np.array(signs, dtype=float)
        out.append((flipped, a))
        out.append((flipped @ quarter, a[[1, 0, 2]]))
    return out


def _pose_errors(truth: Superquadric, fitted: Superquadric) -> tuple[float, float]:
    """(rotation error in degrees, largest semi-axis error / the true extent), the least over the fitted
    superquadric's equivalent parameterisations (`_equivalent_frames`). A fit that put its e1 axis on
    another axis describes the solid only approximately and counts as it is; a nearly round shape has a
    large rotation error whatever the fit (its rotation is not determined)."""
    best_angle, best_axes = np.inf, np.inf
    rt = truth.pose[:3, :3]
    for r, a in _equivalent_frames(fitted):
        c = np.clip((np.trace(rt.T @ r) - 1.0) / 2.0, -1.0, 1.0)
        angle = float(np.degrees(np.arccos(c)))
        if angle < best_angle:
            best_angle, best_axes = angle, float(np.max(np.abs(a - truth.semi_axes)) / truth.extent)
    return best_angle, best_axes


def solina_bajcsy(points: np.ndarray) -> Superquadric:
    """The baseline: least squares on sqrt(a1 a2 a3) (F^e1 - 1) (Solina & Bajcsy 1990), scipy's
    trust-region-reflective solver with e1, e2 in [0.1, 2], started as our fit is (principal axes,
    sqrt(3 var) semi-axes, e1 = e2 = 1); no outlier model."""
    c = points.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((points - c).T))
    v = v[:, ::-1]
    if np.linalg.det(v) < 0:
        v[:, 2] *= -1
    proj = (points - c) @ v
    a0 = np.sqrt(3.0 * np.mean(proj**2, axis=0))
    x0 = np.r_[a0, 1.0, 1.0, Rotation.from_matrix(v).as_rotvec(), c]

    def residual(x: np.ndarray) -> np.ndarray:
        a, e1, e2 = x[:3], x[3], x[4]
        p = (points - x[8:11]) @ Rotation.from_rotvec(x[5:8]).as_matrix()
        f = (np.abs(p[:, 0] / a[0]) ** (2 / e2) + np.abs(p[:, 1] / a[1]) ** (2 / e2)) ** (e2 / e1) + \
            np.abs(p[:, 2] / a[2]) ** (2 / e1)
        return np.sqrt(a[0] * a[1] * a[2]) * (f**e1 - 1.0)

    size = float(np.max(a0))
    lo = np.r_[1e-3 * size * np.ones(3), 0.1, 0.1, -np.inf * np.ones(6)]
    hi = np.r_[1e3 * size * np.ones(3), 2.0, 2.0, np.inf * np.ones(6)]
    r = least_squares(residual, np.clip(x0, lo + 1e-12, hi - 1e-12), bounds=(lo, hi), method="trf", max_nfev=200)
    x = r.x
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(x[5:8]).as_matrix()
    pose[:3, 3] = x[8:11]
    return Superquadric(float(x[3]), float(x[4]), axes=x[:3], pose=pose)


def ours(points: np.ndarray) -> Superquadric:
    return sqgrasp.fit.superquadric(points).shape


def sage(points: np.ndarray) -> Superquadric:
    """sage-superquadric's fit_superquadric with its defaults, in metres (its scale: soft-L1 f_scale 0.05),
    converted back (its pose: Euler zyx [yaw, pitch, roll], local = (p - c) R)."""
    p, _ = _sage_fit(points / 1000.0)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("zyx", [p["yaw"], p["pitch"], p["roll"]]).as_matrix()
    pose[:3, 3] = 1000.0 * np.array([p["cx"], p["cy"], p["cz"]])
    return Superquadric(p["eps1"], p["eps2"], axes=1000.0 * np.array([p["a1"], p["a2"], p["a3"]]), pose=pose)


def methods() -> list[tuple[str, object]]:
    """The methods compared: ours, the Solina-Bajcsy baseline and any public code that is importable."""
    out: list[tuple[str, object]] = [("sqgrasp.fit", ours), ("solina-bajcsy", solina_bajcsy)]
    return out + ([("sage-superquadric", sage)] if _sage_fit is not None else [])


def deformed_shape(rng: np.random.Generator, kind: str) -> Superquadric:
    """A random_shape tapered and/or bent within Superquadric's limits."""
    s = random_shape(rng)
    ax = s.semi_axes
    taper = tuple(rng.uniform(-0.6, 0.6, 2)) if "taper" in kind else (0.0, 0.0)
    alpha = rng.uniform(-np.pi, np.pi)
    reach = ax[0] * (1 + abs(taper[0])) * abs(np.cos(alpha)) + ax[1] * (1 + abs(taper[1])) * abs(np.sin(alpha))
    bend = (rng.uniform(0.2, 0.7) * min(1.0 / reach, np.pi / ax[2]), alpha) if "bend" in kind else (0.0, 0.0)
    return Superquadric(s.e1, s.e2, axes=ax, pose=s.pose, taper=taper, bend=bend)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", type=int, default=40, help="random superquadrics (the issue: 200)")
    ap.add_argument("--points", type=int, default=1000, help="points per cloud for accuracy")
    ap.add_argument("--timing-shapes", type=int, default=20, help="shapes timed at each size")
    ap.add_argument("--timing-only", action="store_true", help="skip the accuracy table")
    ap.add_argument("--composites", type=int, default=20, help="random composites of 2-4 superquadrics")
    ap.add_argument("--composites-only", action="store_true", help="only the several-superquadrics table")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="write the results here too")
    ap.add_argument("--deformed-shapes", type=int, default=20, help="random shapes per deformation (0: skip)")
    ap.add_argument("--deformations-only", action="store_true", help="only the deformation table")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    shapes = [random_shape(rng) for _ in range(args.shapes)]

    results: dict = {"shapes": args.shapes, "points": args.points, "accuracy": {}, "time_ms": {}, "deformed": {}}
    only = args.composites_only or args.deformations_only
    if not only:
        if not args.timing_only:
            accuracy(shapes, args.points, results)
        timing(shapes, args.timing_shapes, results)
    if not args.timing_only and args.composites > 0 and not args.deformations_only:
        composites(args.composites, np.random.default_rng(args.seed + 1), results)
    if not args.timing_only and args.deformed_shapes > 0 and not args.composites_only:
        deformed(args.deformed_shapes, args.points, np.random.default_rng(args.seed + 1), results)
    print(json.dumps(results))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return 0


def accuracy(shapes: list[Superquadric], points: int, results: dict) -> None:
    """The accuracy table: every condition, both methods, medians over `shapes`."""
    print(f"accuracy on {len(shapes)} random superquadrics, {points} points (medians; p90 of Chamfer)")
    print(f"{'condition':<22} {'method':<14} {'chamfer %':>10} {'p90 %':>7} {'|de1|':>7} {'|de2|':>7} "
          f"{'centre %':>9} {'rot deg':>8} {'(p90)':>7} {'axes %':>7} {'(p90)':>7} {'ms/fit':>8}")
    for condition in CONDITIONS:
        for name, method in methods():
            ch, d1, d2, ce, ms, rot, ax = [], [], [], [], [], [], []
            for i, s in enumerate(shapes):
                pts = cloud(s, condition, points, seed=1000 + i)
                t = time.perf_counter()
                f = method(pts)
                ms.append(1e3 * (time.perf_counter() - t))
                ch.append(chamfer(s, f))
                e1, e2 = _exponent_errors(s, f)
                d1.append(e1)
                d2.append(e2)
                ce.append(np.linalg.norm(f.pose[:3, 3] - s.pose[:3, 3]) / s.extent)
                angle, axes_error = _pose_errors(s, f)
                rot.append(angle)
                ax.append(axes_error)
            row = {"chamfer_median": float(np.median(ch)), "chamfer_p90": float(np.percentile(ch, 90)),
                   "de1_median": float(np.median(d1)), "de2_median": float(np.median(d2)),
                   "centre_median": float(np.median(ce)), "ms_median": float(np.median(ms)),
                   "rotation_deg_median": float(np.median(rot)), "rotation_deg_p90": float(np.percentile(rot, 90)),
                   "axes_median": float(np.median(ax)), "axes_p90": float(np.percentile(ax, 90))}
            results["accuracy"].setdefault(condition, {})[name] = row
            print(f"{condition:<22} {name:<14} {100 * row['chamfer_median']:>10.4f} {100 * row['chamfer_p90']:>7.3f} "
                  f"{row['de1_median']:>7.4f} {row['de2_median']:>7.4f} {100 * row['centre_median']:>9.4f} "
                  f"{row['rotation_deg_median']:>8.3f} {row['rotation_deg_p90']:>7.2f} {100 * row['axes_median']:>7.3f} "
                  f"{100 * row['axes_p90']:>7.2f} {row['ms_median']:>8.1f}", flush=True)
    out = results["accuracy"]["20% outliers + noise"]
    ratio = out["solina-bajcsy"]["chamfer_median"] / max(out["sqgrasp.fit"]["chamfer_median"], 1e-300)
    results["outlier_accuracy_ratio"] = ratio
    print(f"20% outliers + noise: the baseline's median Chamfer is {ratio:.1f}x ours")


def timing(shapes: list[Superquadric], count: int, results: dict) -> None:
    """Time per fit at 1,000, 5,000 and 50,000 points (the baseline up to 5,000), medians over `count` shapes."""
    print(f"\ntime per fit (noise 1 %, median of {count} shapes, single thread)")
    print(f"{'points':>8} {'sqgrasp.fit ms':>15} {'solina-bajcsy ms':>17} {'sage-superquadric ms':>21}")
    for n in (1000, 5000, 50000):
        row = {}
        for name, method in methods():
            if name != "sqgrasp.fit" and n > 5000:
                continue
            ms = []
            for i, s in enumerate(shapes[:count]):
                pts = cloud(s, "noise 1%", n, seed=2000 + i)
                t = time.perf_counter()
                method(pts)
                ms.append(1e3 * (time.perf_counter() - t))
            row[name] = float(np.median(ms))
        results["time_ms"][str(n)] = row
        base = f"{row['solina-bajcsy']:>17.1f}" if "solina-bajcsy" in row else f"{'-':>17}"
        other = f"{row['sage-superquadric']:>21.1f}" if "sage-superquadric" in row else f"{'-':>21}"
        print(f"{n:>8} {row['sqgrasp.fit']:>15.1f} {base} {other}", flush=True)


def deformed(count: int, points: int, rng: np.random.Generator, results: dict) -> None:
    """Tapered, bent and both: sqgrasp.fit with the deformation model against without, medians."""
    print(f"\ndeformed superquadrics: {count} random shapes each, {points} points (medians; p90 of Chamfer)")
    print(f"{'deformation':<12} {'condition':<10} {'model':<16} {'chamfer %':>10} {'p90 %':>7} {'ms/fit':>8}")
    for kind in DEFORMATIONS:
        shapes = [deformed_shape(rng, kind) for _ in range(count)]
        for condition in ("clean", "noise 1%"):
            clouds = [cloud(s, condition, points, seed=3000 + i) for i, s in enumerate(shapes)]
            for model in (kind, None):
                ch, ms = [], []
                for s, pts in zip(shapes, clouds):
                    t = time.perf_counter()
                    f = sqgrasp.fit.superquadric(pts, deformations=model).shape
                    ms.append(1e3 * (time.perf_counter() - t))
                    ch.append(chamfer(s, f))
                name = f"deformations={model}" if model else "undeformed"
                row = {"chamfer_median": float(np.median(ch)), "chamfer_p90": float(np.percentile(ch, 90)),
                       "ms_median": float(np.median(ms))}
                results["deformed"].setdefault(kind, {}).setdefault(condition, {})[name] = row
                print(f"{kind:<12} {condition:<10} {name[:16]:<16} {100 * row['chamfer_median']:>10.4f} "
                      f"{100 * row['chamfer_p90']:>7.3f} {row['ms_median']:>8.1f}", flush=True)


def random_composite(rng: np.random.Generator) -> CompositeObject:
    """2-4 random superquadrics (e1, e2 in [0.1, 2], semi-axes 10-50 mm, random turn), each after the first
    centred on a random surface point of an earlier part and pushed out along its normal by up to 0.6 of
    its own smallest semi-axis, so it sinks in; redrawn while less than a fifth of its surface is outer."""
    def part(centre: np.ndarray) -> Superquadric:
        pose = np.eye(4)
        pose[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        pose[:3, 3] = centre
        return Superquadric(rng.uniform(0.1, 2.0), rng.uniform(0.1, 2.0), axes=rng.uniform(10.0, 50.0, 3), pose=pose)

    parts = [part(np.zeros(3))]
    for _ in range(int(rng.integers(2, 5)) - 1):
        for _ in range(100):
            base = parts[int(rng.integers(len(parts)))]
            s = sample_superquadric(base, 1, seed=int(rng.integers(2**31)))
            new = part(np.zeros(3))
            pose = new.pose
            pose[:3, 3] = s.points[0] + s.normals[0] * rng.uniform(0.0, 0.6) * new.semi_axes.min()
            new = Superquadric(new.e1, new.e2, axes=new.semi_axes, pose=pose)
            trial = parts + [new]
            _, exact, w = surface_quadrature(new, new.mesh(16))
            if w @ outside_others(trial, len(parts), exact) > 0.2 * w.sum():
                parts = trial
                break
    return CompositeObject(parts)


def _union_chamfer(truth: CompositeObject, fitted: CompositeObject, samples: int = 20000) -> float:
    """Symmetric point-to-plane Chamfer distance between the outer surfaces / the true largest extent."""
    pa, na = truth.sample_surface(samples, seed=1)
    pb, nb = fitted.sample_surface(samples, seed=2)

    def one_way(q: np.ndarray, ref: np.ndarray, normals: np.ndarray) -> float:
        _, idx = cKDTree(ref).query(q)
        return float(np.mean(np.abs(np.einsum("ij,ij->i", q - ref[idx], normals[idx]))))

    return 0.5 * (one_way(pb, pa, na) + one_way(pa, pb, nb)) / truth.extent


def composites(count: int, rng: np.random.Generator, results: dict) -> None:
    """The several-superquadrics table: union Chamfer of sqgrasp.fit.superquadrics (and of one superquadric
    fitted to the same cloud), right part counts and time, medians over `count` random composites."""
    objs = [random_composite(rng) for _ in range(count)]
    sizes = np.bincount([len(o.parts) for o in objs], minlength=5)[2:]
    print(f"\nseveral superquadrics: {count} random composites ({sizes[0]} of 2 parts, {sizes[1]} of 3, "
          f"{sizes[2]} of 4), 2,000 points on the union's outer surface (medians; p90 of Chamfer)")
    print(f"{'condition':<12} {'method':<20} {'chamfer %':>10} {'p90 %':>7} {'parts right':>12} {'s/fit':>7}")
    out = results.setdefault("composites", {"count": count, "parts": sizes.tolist()})
    for condition, noise in (("clean", 0.0), ("noise 1%", 0.01)):
        rows: dict = {"superquadrics": ([], [], []), "one superquadric": ([], [], [])}
        for i, obj in enumerate(objs):
            pts = sample_composite(obj, 2000, noise=noise, seed=3000 + i).points
            for name, k in (("superquadrics", 8), ("one superquadric", 1)):
                t = time.perf_counter()
                fit = sqgrasp.fit.superquadrics(pts, max_parts=k)
                rows[name][2].append(time.perf_counter() - t)
                rows[name][0].append(_union_chamfer(obj, fit.object))
                rows[name][1].append(len(fit.parts) == len(obj.parts))
        for name, (ch, right, sec) in rows.items():
            row = {"chamfer_median": float(np.median(ch)), "chamfer_p90": float(np.percentile(ch, 90)),
                   "parts_right": float(np.mean(right)), "s_median": float(np.median(sec))}
            out.setdefault(condition, {})[name] = row
            print(f"{condition:<12} {name:<20} {100 * row['chamfer_median']:>10.3f} {100 * row['chamfer_p90']:>7.2f} "
                  f"{100 * row['parts_right']:>11.0f}% {row['s_median']:>7.2f}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
