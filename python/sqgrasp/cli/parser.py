"""The `sqgrasp` argument parser: one function per subcommand adds its arguments and names the function
that runs it (in paper_commands, plan_commands, object_commands and dynamics_commands)."""

from __future__ import annotations

import argparse
from typing import Any, Callable

from . import dynamics_commands, object_commands, paper_commands, plan_commands

Command = Callable[[argparse.Namespace], int]


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, Command]]:
    """The argument parser and the function behind each subcommand."""
    from . import __doc__ as description

    parser = argparse.ArgumentParser(prog="sqgrasp", description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    commands: dict[str, Command] = {}
    for add in (_add_shapes, _add_generate, _add_reproduce, _add_show, _add_train, _add_plan, _add_test, _add_fit,
                _add_validate):
        add(sub, commands)
    return parser, commands


def _add_shapes(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp shapes`: the paper's nine training meshes."""
    p = sub.add_parser("shapes", help="print the sizes of the paper's nine training meshes (and write them with --out)")
    p.add_argument("--out", default=None, help="also write the meshes (.off) into this folder (made if missing)")
    p.add_argument("--resolution", type=int, default=25, help="grid resolution (default 25, the paper's)")
    commands["shapes"] = paper_commands.cmd_shapes


def _add_generate(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp generate`: a sampling protocol tested into a dataset."""
    p = sub.add_parser("generate", help="test a sampling protocol's grasps into a resumable Parquet dataset")
    p.add_argument("--protocol", choices=("paper", "fig3", "noise", "shape_grid"), default="paper",
                   help="paper: 16 positions x 100 grasps on the nine training shapes (14,400); fig3: the 16 x 9 "
                        "grid x 25 on the sphere and the rounded diamond; noise: 160 grasps on the sphere; "
                        "shape_grid: 16 positions x 25 grasps on a 10 x 10 grid of shapes, the same grasps on "
                        "each (40,000: the data of the nearest_shape learner)")
    p.add_argument("--out", default=None, help="dataset folder (default data/<protocol>); rerun to resume")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: every core; 0: "
                                                              "this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDR", help="run on a dask.distributed cluster at "
                                                                      "tcp://HOST:PORT instead")
    p.add_argument("--connect-timeout", type=float, default=10.0, metavar="S",
                   help="seconds to wait for the --scheduler (default 10)")
    p.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    p.add_argument("--resolution", type=int, default=25, help="mesh grid resolution (default 25, the paper's)")
    p.add_argument("--shapes", type=paper_commands.shape_arg, nargs="+", default=None, metavar="E1,E2",
                   help="other shapes than the protocol's (e.g. --shapes 1,1 0.3,1.7)")
    p.add_argument("--n-per-position", type=int, default=None, metavar="N",
                   help="random (roll, spread) pairs per position (default: the protocol's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (the summary is still printed)")
    p.add_argument("--validate", default=None, metavar="PROTOCOL",
                   help="also validate the ok grasps dynamically in Bullet (six_axis, lift or shake): columns held, "
                        "dyn_outcome, dyn_displacement (default: not)")
    p.add_argument("--hand", default="barrett",
                   help="a shipped hand's name (barrett, panda, robotiq_2f85, allegro) or a hand file (.json; "
                        "a URDF hand: save it as one first, Hand.save) (default barrett)")
    commands["generate"] = paper_commands.cmd_generate


def _add_reproduce(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp reproduce`: the paper's whole pipeline and its report."""
    p = sub.add_parser("reproduce", help="run the paper's whole pipeline and write a report (index.html, figures, "
                       "results.json); finished work is reused on a rerun")
    p.add_argument("--out", default="report", help="report folder (default: report)")
    p.add_argument("--quick", action="store_true", help="a reduced configuration in well under a minute")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    p.add_argument("--seed", type=int, default=0, help="sampling and selection seed (default 0)")
    p.add_argument("--splits", type=int, default=5,
                   help="random 135/15 train/test splits whose test error spread is reported (default 5)")
    p.add_argument("--no-graspit", action="store_true",
                   help="leave out the comparison with GraspIt!'s own results on its 360 reference grasps")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    commands["reproduce"] = paper_commands.cmd_reproduce


def _add_show(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp show`: pictures and pages of grasps, datasets, reports, models, fits."""
    p = sub.add_parser("show", help="test one grasp on a superquadric and write its picture and numbers; or show a "
                       "dataset row, a report's planned grasps, a model's plans or a superquadric fit as an "
                       "interactive page")
    p.add_argument("source", nargs="?", default=None, metavar="SOURCE",
                   help="a dataset folder (shows --row), a report folder or its results.json (its planned grasps), "
                        "a model file (plans for --shape) or a fit file from `sqgrasp fit` (the cloud and the fitted "
                        "surfaces; --out draws them too); without it, the grasp given by --shape and the angles")
    p.add_argument("--shape", type=float, nargs=2, default=None, metavar=("E1", "E2"),
                   help="the superquadric's exponents, 0 < E1, E2 <= 2 (e.g. --shape 1 0.3)")
    p.add_argument("--eta", type=float, default=0.0, help="latitude, deg (default 0)")
    p.add_argument("--omega", type=float, default=0.0, help="longitude, deg (default 0)")
    p.add_argument("--roll", type=float, default=0.0, help="roll about the approach, deg (default 0)")
    p.add_argument("--spread", type=float, default=60.0, help="finger spread, deg (default 60)")
    p.add_argument("--material", default="metal", help="object material (default metal)")
    p.add_argument("--resolution", type=int, default=25, help="mesh resolution (default 25)")
    p.add_argument("--out", default=None, help="picture to write (default grasp.png without SOURCE, none with "
                                               "one: a dataset row or a fit; folders are made)")
    p.add_argument("--scene", default=None, help="also export the scene (.glb or .ply)")
    p.add_argument("--html", default=None, help="write the interactive 3-D page here (plotly.js inline, opens "
                                                "offline; default with SOURCE: <name>_<kind>.html)")
    p.add_argument("--open", action="store_true", help="open the page in a web browser, when there is one")
    p.add_argument("--row", type=int, default=None, help="with a dataset: the row to show (default: the best "
                                                         "quality)")
    p.add_argument("--candidates", type=int, default=5, help="with a model: planned maxima to show (default 5)")
    p.add_argument("--width", type=int, default=640, help="picture width, pixels (default 640)")
    p.add_argument("--height", type=int, default=480, help="picture height, pixels (default 480)")
    commands["show"] = object_commands.cmd_show


def _add_train(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp train`: a grasp quality model from a grasp table."""
    p = sub.add_parser("train", help="train the grasp quality SVR on a Parquet grasp table and save it")
    p.add_argument("--data", required=True, help="a dataset folder written by `sqgrasp generate` (read through its "
                   "manifest: an unfinished or mixed one is refused), a Parquet file, or a folder of Parquet files "
                   "(columns e1, e2, eta, omega, roll, spread, quality; optional features f0..f8)")
    p.add_argument("--out", default="model.joblib", help="model file to write (default: model.joblib; folders are "
                                                         "made)")
    p.add_argument("--selection", choices=("paper", "all", "threshold"), default="paper",
                   help="paper: best --n-best per shape, --n-test of them for testing (default)")
    p.add_argument("--n-best", type=int, default=150, help="grasps kept per shape (default 150)")
    p.add_argument("--n-test", type=int, default=15, help="of those, test grasps per shape (default 15)")
    p.add_argument("--test-fraction", type=float, default=0.1, help="test share for --selection all/threshold")
    p.add_argument("--threshold", type=float, default=None, help="quality threshold for --selection threshold")
    p.add_argument("--seed", type=int, default=0, help="selection seed (default 0)")
    p.add_argument("--epsilon", type=float, default=0.02, help="SVR epsilon (default 0.02)")
    p.add_argument("--gamma", type=float, default=0.1, help="RBF gamma, the paper's sigma (default 0.1)")
    p.add_argument("--C", type=float, default=600.0, help="SVR C (default 600)")
    p.add_argument("--scale", action="store_true", help="standardise features (the paper did not)")
    p.add_argument("--learner", default="svr",
                   help="svr (the paper's, default), gp, gbt, mlp, two_stage or nearest_shape (a grasp library: "
                        "train it on a `generate --protocol shape_grid` dataset with --selection all "
                        "--test-fraction 0; see sqgrasp.learn.learners())")
    p.add_argument("--learner-param", action="append", metavar="NAME=VALUE",
                   help="a parameter of a --learner other than svr, VALUE as JSON (repeatable), e.g. max_iter=200")
    p.add_argument("--allow-duplicates", action="store_true",
                   help="accept test grasps that repeat training grasps (refused by default: the test error "
                        "would not measure generalisation)")
    commands["train"] = paper_commands.cmd_train


def _add_plan(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp plan`: grasps for a shape with a model, or for any object."""
    p = sub.add_parser("plan", help="plan a grasp: for a shape with a trained model (MODEL --e1 --e2), or the best "
                                    "grasp of any object for a budget of simulations (--mesh FILE or --cloud FILE)")
    p.add_argument("model", nargs="?", default=None,
                   help="model file written by `sqgrasp train` (a pickle: load only files you trust; its header is "
                        "checked before it is read); with --mesh/--cloud optional (default: the shipped priors: on a mesh "
                        "the geometry prior on the mesh itself, on a cloud's fit the GP on superquadrics; a MODEL "
                        "plans on the mesh's fitted superquadric)")
    p.add_argument("--e1", type=float, default=None, help="shape exponent e1, 0 < e1 <= 2 (with MODEL)")
    p.add_argument("--e2", type=float, default=None, help="shape exponent e2, 0 < e2 <= 2 (with MODEL)")
    p.add_argument("--mesh", default=None, help="plan on this object: a mesh file, URDF or SDF (sqgrasp.plan)")
    p.add_argument("--cloud", default=None, help="plan on this point cloud (PLY, PCD, XYZ, NPY): a superquadric is "
                                                 "fitted and grasped")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the object's length unit (default: m for URDF/SDF, mm otherwise)")
    p.add_argument("--budget", type=int, default=200, help="simulations to spend (default 200)")
    p.add_argument("--strategy", default="learned+search",
                   help="random, search, learned or learned+search (default)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--png", default=None, help="write a picture of the planned grasp here")
    p.add_argument("--candidates", type=int, default=5,
                   help="distinct local maxima to keep (default 5; the paper's single ascent is always one of them; "
                        "1 gives the paper's plan alone)")
    p.add_argument("--simulate", action="store_true", help="re-simulate the candidates with the grasp tester")
    p.add_argument("--hand", default="barrett",
                   help="the hand: a name from sqgrasp.hands() (barrett, panda, robotiq_2f85, allegro), a hand file "
                        "(.json) or a URDF (.urdf, with its .sqgrasp.json side file) (default barrett)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    commands["plan"] = plan_commands.cmd_plan


def _add_test(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp test`: random grasps on your own object."""
    p = sub.add_parser("test", help="test random grasps on your own object (a mesh file, URDF or SDF) and print "
                                    "what the mesh is, the status counts and the best grasps")
    p.add_argument("object", help="a mesh file (OBJ, STL, PLY, OFF, GLB, ...), or a URDF/SDF object's collision geometry")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the file's length unit (default: m for URDF/SDF, mm otherwise); a warning says when the "
                        "object's size suggests other units")
    p.add_argument("--scale", type=float, default=None, help="multiply the coordinates first (default 1)")
    p.add_argument("--repair", action="store_true", help="close small holes and fix winding (trimesh) first")
    p.add_argument("--grasps", type=int, default=200, help="random grasps on the surface (default 200)")
    p.add_argument("--seed", type=int, default=0, help="seed of the grasps (default 0)")
    p.add_argument("--material", default="metal", help="the object's material (default metal)")
    p.add_argument("--out", default=None, help="write every grasp as CSV (point, normal, roll, spread, status, quality)")
    p.add_argument("--hand", default="barrett",
                   help="the hand: a name from sqgrasp.hands() (barrett, panda, robotiq_2f85, allegro), a hand file "
                        "(.json) or a URDF (.urdf, with its .sqgrasp.json side file) (default barrett)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    commands["test"] = object_commands.cmd_test


def _add_fit(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp fit`: superquadrics fitted to a cloud or a mesh."""
    p = sub.add_parser("fit", help="fit a superquadric (or several) to a point cloud or a mesh's surface and write "
                                   "a fit file (sqgrasp show FIT draws it)")
    p.add_argument("file", help="a point cloud (PLY without faces, PCD, XYZ, TXT, CSV, PTS, NPY, NPZ) or a mesh "
                                "(OBJ, STL, PLY with faces, OFF, GLB, ..., URDF, SDF: points sampled on its surface)")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the file's length unit (default: m for URDF/SDF, mm otherwise); the fit is in mm")
    p.add_argument("--max-parts", type=int, default=1, metavar="K",
                   help="fit up to K superquadrics (default 1: one superquadric)")
    p.add_argument("--outlier-ratio", type=float, default=0.1,
                   help="prior share of outliers, 0 <= R < 1 (default 0.1; 0: plain least squares)")
    p.add_argument("--seed", type=int, default=0, help="seed of the fit, of a mesh's surface points and of the "
                                                       "points the file keeps (default 0)")
    p.add_argument("--points", type=int, default=5000, help="points sampled on a mesh's surface (default 5,000)")
    p.add_argument("--out", default="fit.json", help="fit file to write (default fit.json; folders are made)")
    p.add_argument("--png", default=None, help="also draw the cloud and the fitted surfaces to this PNG")
    commands["fit"] = object_commands.cmd_fit


def _add_validate(sub: Any, commands: dict[str, Command]) -> None:
    """`sqgrasp validate`: random grasps tested and validated dynamically in Bullet."""
    p = sub.add_parser("validate", help="test random grasps on a superquadric or a mesh and validate the ok ones "
                                        "dynamically in Bullet: how many hold, overall and by epsilon")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--shape", type=float, nargs=2, default=None, metavar=("E1", "E2"),
                      help="a superquadric's exponents, 0 < E1, E2 <= 2 (e.g. --shape 1 1: the sphere)")
    what.add_argument("--mesh", default=None, metavar="FILE", help="a mesh file (OBJ, STL, PLY, OFF, ...), URDF or SDF")
    p.add_argument("--units", choices=("mm", "cm", "m"), default=None,
                   help="the --mesh file's length unit (default: m for URDF/SDF, mm otherwise)")
    p.add_argument("--grasps", type=int, default=100, help="random grasps on the surface, as `sqgrasp test` draws "
                                                           "them (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the grasps (default 0)")
    p.add_argument("--protocol", default="six_axis", help="six_axis (the default: the weight along +-x, +-y, +-z), "
                                                          "lift (gravity -z, the hand lifted 100 mm, held 0.5 s) or "
                                                          "shake (lift, then a vertical shake and a twist)")
    p.add_argument("--threads", type=int, default=None, help="threads (default: every core; results are the same)")
    p.add_argument("--resolution", type=int, default=25, help="with --shape: the mesh resolution (default 25)")
    p.add_argument("--material", default="metal", help="the object's material (default metal)")
    p.add_argument("--hand", default="barrett",
                   help="the hand: a name from sqgrasp.hands() (barrett, panda, allegro; robotiq_2f85's four-bar "
                        "is refused), a hand file (.json) or a URDF (.urdf, with its .sqgrasp.json side file) "
                        "(default barrett)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    commands["validate"] = dynamics_commands.cmd_validate
