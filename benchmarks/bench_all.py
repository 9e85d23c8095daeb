"""Every speed figure of the README in one command: the grasp tester per stage (bench_tester), epsilon
against qhull and CGAL (bench_epsilon), and the paper's 14,400-grasp dataset written by
`sqgrasp.generate` on 1 and 2 worker processes, side by side in one run.

    .venv/bin/python benchmarks/bench_all.py            # about 6 minutes on 2 cores
    .venv/bin/python benchmarks/bench_all.py --quick    # smaller samples, about 3 minutes

Prints each benchmark's table, then a summary table (the README's), and writes
benchmarks/results/all.json (with tester.json, epsilon.json and shapes.json beside it). Every absolute
figure is stamped with the CPU model (/proc/cpuinfo), the core count and the UTC date of the run, in
the JSON and in the table's heading line. `--write-readme` also replaces README.md's speed table, the
text between the marker lines `<!-- bench_all:begin -->` and `<!-- bench_all:end -->`, with this run's
table (it fails, changing nothing, when the markers are missing). The dataset runs go to a
temporary folder that is removed afterwards; each is a fresh run (no chunk reused), epsilon and volume
on, like `sqgrasp generate --protocol paper`. Wall times include starting the worker processes and
writing every chunk (Parquet, checksums, fsync).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_epsilon  # noqa: E402
import bench_shapes  # noqa: E402
import bench_tester  # noqa: E402

import sqgrasp  # noqa: E402


README = HERE.parent / "README.md"
BEGIN, END = "<!-- bench_all:begin -->", "<!-- bench_all:end -->"


def machine() -> dict:
    """CPU model, cores and the UTC date: the provenance every absolute figure carries."""
    model = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {"cpu_model": model, "cores": cores, "utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "node": platform.node(), "python": platform.python_version(), "load_average": os.getloadavg()[0]}


def replace_between_markers(text: str, table: str) -> str:
    """text with the lines between the begin and end markers replaced by `table`; ValueError naming
    what is missing when the markers are absent, repeated or out of order."""
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ValueError(f"README.md must hold exactly one {BEGIN} line followed by one {END} line around the "
                         f"speed table (found {text.count(BEGIN)} begin and {text.count(END)} end markers); "
                         "nothing was written")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{table.rstrip()}\n{END}{tail}"


def dataset_wall(workers: int, volume: bool, repeats: int) -> dict:
    """Median wall time of `repeats` fresh paper-protocol runs on `workers` processes."""
    walls = []
    for _ in range(repeats):
        out = pathlib.Path(tempfile.mkdtemp(prefix="sqgrasp-bench-"))
        try:
            t0 = time.perf_counter()
            s = sqgrasp.generate("paper", out / "ds", workers=workers, progress=False,
                                 tester_options={"compute_volume": volume})
            walls.append(time.perf_counter() - t0)
            grasps = s.grasps_run
        finally:
            shutil.rmtree(out, ignore_errors=True)
    walls.sort()
    return {"workers": workers, "volume": volume, "grasps": grasps, "wall_s": walls[len(walls) // 2],
            "all_wall_s": walls}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="bench_tester --quick, 100 epsilon sets, one dataset run each")
    ap.add_argument("--out", default=str(HERE / "results" / "all.json"))
    ap.add_argument("--write-readme", action="store_true",
                    help=f"replace README.md's speed table between {BEGIN} and {END} with this run's")
    args = ap.parse_args()
    if args.write_readme:  # fail before minutes of benchmarks, not after
        replace_between_markers(README.read_text(), "")
    mach = machine()

    print("== grasp tester (benchmarks/bench_tester.py) ==")
    sys.argv = [str(HERE / "bench_tester.py")] + (["--quick"] if args.quick else [])
    bench_tester.main()
    tester = json.loads((HERE / "results" / "tester.json").read_text())

    print("\n== epsilon (benchmarks/bench_epsilon.py) ==")
    bench_epsilon.main(["--sets", "100" if args.quick else "300"])
    eps = json.loads((HERE / "results" / "epsilon.json").read_text())

    print("\n== real objects beside superquadrics (benchmarks/bench_shapes.py) ==")
    shp = bench_shapes.main(["--quick"] if args.quick else [])

    print("\n== the paper's dataset (sqgrasp.generate, 14,400 grasps, fresh folder each run) ==")
    repeats = 1 if args.quick else 3
    data = {"w1": dataset_wall(1, True, repeats), "w2": dataset_wall(2, True, repeats),
            "w2_epsilon_only": dataset_wall(2, False, repeats)}
    for k, r in data.items():
        print(f"{k:>16}: {r['wall_s']:.2f} s wall (runs: {', '.join(f'{w:.2f}' for w in r['all_wall_s'])})")
    scaling = data["w1"]["wall_s"] / data["w2"]["wall_s"]
    print(f"  1 -> 2 workers: {scaling:.2f}x")

    ft, fq = tester["fast"], tester["fast_quality"]
    six = next(r for r in eps["rows"] if r["contacts"] == 6)
    r25, r100 = tester["resolution"]["25"], tester["resolution"]["100"]
    rows = [
        ("one grasp (place, approach, close, contacts), median, 1 thread", f"{ft['median_total_ms']:.2f} ms",
         f"FCL path {tester['fcl_subset']['median_total_ms']:.1f} ms; GraspIt! 13.4 ms"),
        ("the same with epsilon and volume", f"{fq['median_total_ms']:.2f} ms (mean {fq['mean_total_ms']:.2f})",
         "GraspIt! 19.4 ms"),
        ("  per stage: approach / close / contacts / quality",
         " / ".join(f"{fq['median_ms'][k]:.3f}" for k in ("approach", "close", "contacts", "quality")) + " ms",
         "GraspIt! 3.7 / 9.4 / - / 6.0 ms"),
        ("epsilon of a 6-contact grasp, median / p99",
         f"{six['fast_us']['median']:.0f} µs / {six['fast_us']['p99']:.0f} µs",
         f"qhull {six['qhull_us']['median'] / 1e3:.1f} ms ({six['ratio_qhull_over_fast']:.0f}x), "
         f"CGAL hull {six['hull_us']['median'] / 1e3:.1f} ms"),
        ("the paper's 14,400 grasps, 2 workers, epsilon only / with volume",
         f"{data['w2_epsilon_only']['wall_s']:.1f} s / {data['w2']['wall_s']:.1f} s", "about 4 hours in the paper"),
        ("1 worker -> 2 workers (with volume)", f"{data['w1']['wall_s']:.1f} s -> {data['w2']['wall_s']:.1f} s "
         f"({scaling:.2f}x)", ""),
        ("mesh resolution 25 -> 100", f"x{r100['fast']['median_total_ms'] / r25['fast']['median_total_ms']:.1f} "
         f"per grasp for x{r100['triangles'] / r25['triangles']:.1f} triangles",
         f"FCL path x{r100['fcl']['median_total_ms'] / r25['fcl']['median_total_ms']:.1f}"),
        ("memory per tester (resolution 25)", f"{r25['rss_per_tester_bytes'] / 2**20:.2f} MB", ""),
    ]
    for name, r in shp["shapes"].items():
        e, v = r["epsilon_only"], r["with_volume"]
        w = r["wall_2_threads_s"]
        rows.append((f"{name} ({r['triangles']} triangles): one grasp, median / p99, epsilon only; with volume",
                     f"{e['median_ms']:.2f} / {e['p99_ms']:.1f} ms; {v['median_ms']:.2f} / {v['p99_ms']:.1f} ms",
                     f"{r['grasps']} grasps on 2 threads: {w['epsilon_only']:.2f} s; {w['with_volume']:.2f} s "
                     f"(up to {v['contacts_max']} contacts)"))
    stamp = (f"Measured by `benchmarks/bench_all.py{' --quick' if args.quick else ''}` on {mach['cpu_model']}, "
             f"{mach['cores']} cores, {mach['utc']} (load average {mach['load_average']:.1f} at the start). "
             "Every figure in this table is from that one run.")
    table = "\n".join([stamp, "", "| | sqgrasp | reference |", "|---|---|---|"] +
                      [f"| {name} | {ours} | {ref} |" for name, ours, ref in rows])
    print("\n== summary ==")
    print(table)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"machine": mach, "quick": args.quick, "dataset": data, "scaling_1_to_2_workers": scaling,
                               "shapes": shp, "table": table,
                               "summary": [{"what": a, "sqgrasp": b, "reference": c} for a, b, c in rows]}, indent=1))
    print(f"wrote {out}")
    if args.write_readme:
        README.write_text(replace_between_markers(README.read_text(), table))
        print(f"rewrote the speed table in {README}")


if __name__ == "__main__":
    main()
