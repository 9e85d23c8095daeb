"""The command line as a user meets it: output paths checked before any work, one-line errors, flags
that need each other, signals, the defaults the README states, and a script without the __main__ guard."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp import learn
from sqgrasp.cli import main

RES = 13  # small meshes: these tests are about the command line, not the grasps


def _run(args: list[str], cwd: Path, timeout: float = 300, **kw) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=timeout, **kw)


def test_shapes_writes_files_only_when_asked(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["shapes", "--resolution", str(RES)]) == 0
    assert "(1.0, 0.3)" in capsys.readouterr().out
    assert list(tmp_path.iterdir()) == []
    assert main(["shapes", "--resolution", str(RES), "--out", "m/eshes"]) == 0
    assert len(list((tmp_path / "m" / "eshes").glob("*.off"))) == 9


def test_output_paths_are_checked_before_the_work(tmp_path: Path, capsys) -> None:
    (tmp_path / "a_file").write_text("x")
    cases = [
        (["train", "--data", "missing", "--out", str(tmp_path / "a_file" / "m.joblib")], "is a file, not a folder"),
        (["train", "--data", "missing", "--out", str(tmp_path)], "is a folder"),
        (["train", "--data", "missing", "--out", "/proc/sqgrasp/m.joblib"], "cannot write in"),
        (["generate", "--protocol", "noise", "--out", str(tmp_path / "a_file"), "--quiet"], "is a file, not a folder"),
        (["show", "--shape", "1", "1", "--out", str(tmp_path / "a_file" / "g.png")], "is a file, not a folder"),
    ]
    for argv, msg in cases:
        t0 = time.perf_counter()
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") <= 2 and "Traceback" not in err, (argv, err)
        assert time.perf_counter() - t0 < 5.0  # refused up front, not after reading or testing anything
    # Missing folders of an output are made (the same rule for every command).
    assert main(["show", "--shape", "1", "1", "--resolution", str(RES), "--out", str(tmp_path / "new" / "g.png")]) == 0
    assert (tmp_path / "new" / "g.png").is_file()


def test_flags_that_need_each_other_and_ranges(tmp_path: Path, capsys) -> None:
    assert main(["train", "--data", "x", "--selection", "threshold"]) == 2
    assert "--selection threshold needs --threshold" in capsys.readouterr().err
    assert main(["train", "--data", "x", "--threshold", "0.1"]) == 2
    assert "--threshold is only used with --selection threshold" in capsys.readouterr().err
    for argv, msg in ((["--eta", "100"], "--eta 100 is outside"), (["--spread", "-5"], "--spread -5 is outside"),
                      (["--width", "0"], "--width 0 is not a picture size")):
        assert main(["show", "--shape", "1", "1", "--out", str(tmp_path / "g.png")] + argv) == 2
        assert msg in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["show", "--help"])
    helptext = capsys.readouterr().out
    assert "exponents" in helptext and "pixels" in helptext


def test_unreachable_scheduler_says_what_it_waits_for(tmp_path: Path, capsys) -> None:
    pytest.importorskip("distributed")
    t0 = time.perf_counter()
    rc = main(["generate", "--protocol", "noise", "--out", str(tmp_path / "d"), "--quiet",
               "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and time.perf_counter() - t0 < 20
    assert "connecting to the dask scheduler at tcp://127.0.0.1:9 (waiting up to 1 s" in err
    assert "could not connect to the dask scheduler at tcp://127.0.0.1:9 within 1 s" in err


def test_noise_summary_gives_the_std(tmp_path: Path, capsys) -> None:
    assert main(["generate", "--protocol", "noise", "--out", str(tmp_path / "n"), "--workers", "0",
                 "--resolution", str(RES), "--quiet"]) == 0
    out = capsys.readouterr().out
    q = sqgrasp.load_dataset(tmp_path / "n").column("quality").to_numpy()
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("(1, 1)"))
    mean, std = (float(v) for v in line.split()[-2:])
    assert mean == pytest.approx(q.mean(), abs=5e-5) and std == pytest.approx(np.std(q), abs=5e-5)
    assert std > 0


def test_train_reports_progress_and_refuses_duplicated_data(tmp_path: Path, capsys) -> None:
    proto = sqgrasp.paper_protocol(seed=0, shapes=[(1.0, 1.0)], n_per_position=12)
    sqgrasp.generate(proto, tmp_path / "all" / "a", workers=0, progress=False, resolution=RES)
    model = tmp_path / "m" / "model.joblib"
    argv = ["train", "--selection", "all", "--out", str(model)]
    assert main(argv + ["--data", str(tmp_path / "all" / "a")]) == 0
    cap = capsys.readouterr()
    assert "reading" in cap.err and "fitted on 173 grasps" in cap.err and "test:  n=19" in cap.out
    assert learn.load_model(model).training_metadata_["n_rows"] == 192
    # The same dataset twice (a copy beside it) is refused as a parent folder...
    import shutil

    shutil.copytree(tmp_path / "all" / "a", tmp_path / "all" / "b")
    assert main(argv + ["--data", str(tmp_path / "all")]) == 2
    assert "not one dataset: it holds 2 dataset folder(s) (a, b)" in capsys.readouterr().err
    # ...and as flat Parquet files whose rows repeat.
    flat = tmp_path / "flat"
    flat.mkdir()
    for name in ("a", "b"):
        for i, f in enumerate(sorted((tmp_path / "all" / name / "chunks").glob("*.parquet"))):
            shutil.copy(f, flat / f"{name}{i:02d}.parquet")
    assert main(argv + ["--data", str(flat)]) == 2
    assert "test grasps repeat a training grasp" in capsys.readouterr().err
    assert main(argv + ["--data", str(flat), "--allow-duplicates"]) == 0


def test_a_script_without_the_main_guard_gets_one_line(tmp_path: Path) -> None:
    body = f'import sqgrasp\nsqgrasp.generate("noise", "d", workers=2, progress=False, resolution={RES})\nprint("done")\n'
    (tmp_path / "bare.py").write_text(body)
    done = _run(["bare.py"], tmp_path)
    assert done.returncode != 0
    assert 'no `if __name__ == "__main__":` guard' in done.stderr
    assert done.stderr.count("\n") < 30 and "leaked" not in done.stderr, done.stderr
    guarded = "import sqgrasp\n\nif __name__ == '__main__':\n" + textwrap.indent(body.split("\n", 1)[1], "    ")
    (tmp_path / "guarded.py").write_text(guarded)
    done = _run(["guarded.py"], tmp_path)
    assert done.returncode == 0 and "done" in done.stdout, done.stderr
    assert sqgrasp.load_dataset(tmp_path / "d").num_rows == 160


def test_sigterm_during_generate_stops_cleanly(tmp_path: Path) -> None:
    out = tmp_path / "t"
    cmd = [sys.executable, "-m", "sqgrasp", "generate", "--protocol", "paper", "--out", str(out), "--workers", "2",
           "--quiet", "--resolution", str(RES)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "chunks").is_dir() and len(list((out / "chunks").glob("*.json"))) >= 2:
            break
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted; finished chunks are kept" in err
    assert "leaked semaphore" not in err and "Traceback" not in err, err


def test_plan_defaults_to_five_candidates_with_or_without_simulation() -> None:
    from sqgrasp.cli import build_parser

    parser, _ = build_parser()
    assert parser.parse_args(["plan", "m", "--e1", "1", "--e2", "1"]).candidates == 5
    import inspect

    assert inspect.signature(sqgrasp.plan_and_test).parameters["candidates"].default == 5
    assert math.isclose(parser.parse_args(["generate"]).connect_timeout, 10.0)


def test_validate_counts_what_the_api_gives(capsys) -> None:
    import json

    from sqgrasp.cli.object_commands import random_grasps
    from sqgrasp.objects import MeshObject

    argv = ["validate", "--shape", "1", "1", "--grasps", "4", "--seed", "2", "--resolution", str(RES), "--threads", "1"]
    assert main(argv + ["--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    sq = sqgrasp.Superquadric(1.0, 1.0)
    tester = sqgrasp.GraspTester.for_object(sqgrasp.barrett_hand(), sq, RES)
    b = tester.test_many(*random_grasps(MeshObject(sq.mesh(RES)), 4, 2), threads=1, validate="six_axis")
    ok = b.status == 0
    assert info["grasps"] == 4 and info["validated"] == int(ok.sum())
    assert info["force_closure"] == int(np.sum(b.quality > 0)) and info["held"] == int(b.held.sum())
    assert info["held_rate"] == (int(b.held.sum()) / int(ok.sum()) if ok.any() else None)
    assert [r["bin"] for r in info["by_epsilon"]] == ["0", "0-0.1", "0.1-0.2", "0.2-0.3", ">=0.3"]
    assert sum(r["grasps"] for r in info["by_epsilon"]) == info["validated"]
    assert sum(r["held"] for r in info["by_epsilon"]) == info["held"]
    assert sum(info["outcomes"].values()) == 4 and info["outcomes"]["not_run"] == 4 - info["validated"]
    assert main(argv) == 0  # the table
    out = capsys.readouterr().out
    assert f"held {info['held']} of {info['validated']} validated" in out and ">=0.3" in out


def test_validate_refuses_bad_flags_by_name(tmp_path: Path, capsys) -> None:
    cases = [(["--shape", "3", "1"], "--shape 3 1 is out of range"), (["--shape", "1", "1", "--grasps", "0"], "--grasps 0"),
             (["--shape", "1", "1", "--units", "m"], "--units is only used with --mesh"),
             (["--shape", "1", "1", "--protocol", "wobble"], "--protocol 'wobble' is not a protocol: allowed six_axis, lift, shake"),
             (["--shape", "1", "1", "--threads", "0"], "--threads 0 is out of range"),
             (["--mesh", str(tmp_path / "missing.stl")], "missing.stl")]
    for argv, msg in cases:
        assert main(["validate", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err, (argv, err)
    for argv in ([], ["--shape", "1", "1", "--mesh", "x.stl"]):  # exactly one of --shape and --mesh
        with pytest.raises(SystemExit) as exc:
            main(["validate", *argv])
        assert exc.value.code == 2 and "--shape" in capsys.readouterr().err


def test_validate_any_hand_on_a_mesh_in_metres(tmp_path: Path, capsys) -> None:
    """`--hand panda` on a 40 x 50 x 60 mm box written in metres: the jaws hold some grasps (their DOF
    couples them), the counts add up, and a four-bar hand is refused with the reason, not a traceback."""
    import json

    import trimesh

    path = tmp_path / "box_m.obj"
    trimesh.creation.box((0.04, 0.05, 0.06)).export(path)
    argv = ["validate", "--mesh", str(path), "--units", "m", "--grasps", "20", "--threads", "1"]
    assert main(argv + ["--hand", "panda", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["hand"] == "panda" and 0.11 < info["mass_kg"] < 0.13  # 120 cm^3 of water
    assert info["validated"] > 0 and 0 < info["held"] <= info["validated"]
    assert sum(info["outcomes"].values()) == 20
    assert main(argv + ["--hand", "robotiq_2f85"]) == 2
    err = capsys.readouterr().err
    assert "closed linkage" in err and "left_inner_finger_joint" in err and "Traceback" not in err
    assert main(argv + ["--hand", "no_such_hand"]) == 2
    assert "--hand 'no_such_hand' is neither a known hand" in capsys.readouterr().err


def test_validate_runs_the_lift_protocol(capsys) -> None:
    import json

    assert main(["validate", "--shape", "1", "1", "--grasps", "3", "--resolution", str(RES), "--protocol", "lift",
                 "--threads", "1", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["protocol"] == "lift" and info["grasps"] == 3
    assert info["held"] + sum(v for k, v in info["outcomes"].items() if k not in ("held", "not_run")) == info["validated"]


def test_generate_validate_adds_the_columns(tmp_path: Path, capsys) -> None:
    out = tmp_path / "d"
    argv = ["generate", "--protocol", "paper", "--shapes", "1,1", "--n-per-position", "1", "--resolution", str(RES),
            "--workers", "0", "--quiet", "--out", str(out)]
    assert main(argv + ["--validate", "wobble"]) == 2
    assert "--validate 'wobble' is not a protocol: allowed six_axis, lift, shake" in capsys.readouterr().err
    assert not out.exists()
    assert main(argv + ["--validate", "lift"]) == 0
    printed = capsys.readouterr().out
    table = sqgrasp.load_dataset(out)
    outcome = table.column("dyn_outcome").to_pylist()
    ran = [o for o in outcome if o != "not_run"]
    assert f"dynamic validation (lift): held {ran.count('held')} of {len(ran)} validated" in printed
    assert sqgrasp.dataset.read_manifest(out)["config"]["dynamics"]["protocol"] == "lift"
    assert table.column("held").to_pylist() == [o == "held" for o in outcome]
