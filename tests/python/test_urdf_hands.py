"""URDF hands (sqgrasp.urdf_hand, sqgrasp.convex_parts, sqgrasp.hand/hands): forward kinematics of every
shipped URDF hand against yourdfpy's own (an independent implementation of URDF kinematics, mimic joints
included), parallel-jaw closing against the box's and sphere's geometry, mimic coupling, limits, convex
decomposition against the mesh's volume, and bad URDFs refused naming the element."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp.convex_parts import convex_hull, convex_parts
from sqgrasp.hand import barrett_file
from sqgrasp.urdf_hand import hand_file_from_urdf

yourdfpy = pytest.importorskip("yourdfpy")

ROOT = Path(__file__).resolve().parents[2]
HANDS = ROOT / "third_party" / "hands"
SHIPPED = {"panda": "panda/panda_hand.urdf", "robotiq_2f85": "robotiq_2f85/robotiq_2f85.urdf",
           "allegro": "allegro/allegro_right_hand.urdf"}


def urdf_values(config: dict, hand: sqgrasp.Hand, dofs: np.ndarray, robot) -> dict[str, float]:
    """The URDF values (m, rad) of the actuated joints for sqgrasp DOF values, from the side file's
    definition (open + or - c) alone; yourdfpy then computes the mimic joints itself."""
    cfg = {}
    named = {}
    for e in config["dofs"]:
        j = robot.joint_map[e["joint"]]
        k = 1000.0 if j.type == "prismatic" else 1.0
        sign = 1.0 if e.get("close", "increase") == "increase" else -1.0
        default_open = j.limit.lower if sign > 0 else j.limit.upper
        named[e["joint"]] = (e["name"], float(e.get("open", default_open)), sign, k)
    for jname in robot.actuated_joint_names:
        if jname in named:
            dof, open_value, sign, k = named[jname]
            cfg[jname] = open_value + sign * dofs[hand.dof_names.index(dof)] / k
        else:  # held open: at 0, or the nearest limit
            j = robot.joint_map[jname]
            cfg[jname] = min(max(0.0, j.limit.lower), j.limit.upper)
    return cfg


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_hand_kinematics_equal_yourdfpy(name: str) -> None:
    urdf = HANDS / SHIPPED[name]
    config = json.loads(urdf.with_name(urdf.stem + ".sqgrasp.json").read_text())
    hand = sqgrasp.hand(name)
    robot = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False, load_collision_meshes=False)
    base = config["base_link"]
    lim = hand.dof_limits
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(1000):
        c = rng.uniform(lim[:, 0], lim[:, 1])
        ours = hand.link_poses(c)
        robot.update_cfg(urdf_values(config, hand, c, robot))
        for i, link in enumerate(hand.link_names):
            theirs = robot.get_transform(link, base)
            worst = max(worst, float(np.abs(ours[i][:3, 3] - 1000.0 * theirs[:3, 3]).max()),
                        1000.0 * float(np.abs(ours[i][:3, :3] - theirs[:3, :3]).max()))
    assert worst <= 1e-6, f"{name}: largest difference {worst:g} mm (rotation entries scaled by 1 m)"


def test_shipped_hand_files_are_the_conversion_of_their_urdfs() -> None:
    import subprocess
    import sys

    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "build_hands.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr


def test_hands_lists_and_loads_the_shipped_hands() -> None:
    assert {"barrett", "panda", "robotiq_2f85", "allegro"} <= set(sqgrasp.hands())
    assert sqgrasp.hand("barrett") is sqgrasp.barrett_hand()
    panda = sqgrasp.hand("panda")
    assert panda.link_names == ["panda_hand", "panda_leftfinger", "panda_rightfinger"]
    assert panda.joint_names == ["panda_finger_joint1", "panda_finger_joint2"]
    assert panda.joint_types == ["prismatic", "prismatic"]
    assert panda.dof_names == ["close"] and panda.dof_units == ["mm"]
    np.testing.assert_allclose(panda.dof_limits, [[0.0, 40.0]])
    with pytest.raises(ValueError, match=r"name = 'pand' is not a known hand: allowed .*'panda'"):
        sqgrasp.hand("pand")


def test_loaded_urdf_hand_saves_as_a_hand_file(tmp_path: Path) -> None:
    hand = sqgrasp.load_hand(HANDS / SHIPPED["robotiq_2f85"])
    saved = sqgrasp.load_hand(hand.save(tmp_path / "robotiq.json"))
    assert saved.link_names == hand.link_names and saved.joint_names == hand.joint_names
    c = np.array([0.5])
    np.testing.assert_array_equal(saved.link_poses(c), hand.link_poses(c))


def test_mimic_joints_move_together() -> None:
    hand = sqgrasp.hand("robotiq_2f85")
    # The URDF: finger_joint leads; right_outer_knuckle and both inner knuckles follow it x1, the inner
    # fingers x-1 (their pads stay parallel).
    signs = {"finger_joint": 1, "left_inner_finger_joint": -1, "left_inner_knuckle_joint": 1,
             "right_outer_knuckle_joint": 1, "right_inner_finger_joint": -1, "right_inner_knuckle_joint": 1}
    for c in (0.0, 0.3, 0.8):
        q = hand.joint_values([c])
        for name, value in zip(hand.joint_names, q):
            assert value == pytest.approx(signs[name] * c, abs=1e-15), name


def _box(extents: tuple[float, float, float], center: tuple[float, float, float]) -> sqgrasp.Mesh:
    import trimesh

    m = trimesh.creation.box(extents=extents)
    return sqgrasp.Mesh(np.asarray(m.vertices) + center, np.asarray(m.faces))


def _pad_faces(hand: sqgrasp.Hand, result) -> tuple[float, float]:
    """y of the two fingertip pads' inner faces (world = palm frame here) from the final joints."""
    poses = hand.link_poses_from_joints(result.joints, np.eye(4))
    inner = []
    for link, side in ((1, -1), (2, 1)):  # left finger's pad faces -y, right finger's +y
        part = max(hand.link_parts()[link], key=lambda m: m.vertices[:, 2].max())  # the rubber tip
        y = part.vertices @ poses[link][:3, :3].T + poses[link][:3, 3]
        inner.append(float(y[:, 1].min() if side < 0 else y[:, 1].max()))
    return inner[0], inner[1]


@pytest.mark.parametrize("offset", [0.0, 6.0])
def test_parallel_jaw_closes_on_a_box_to_its_width(offset: float) -> None:
    hand = sqgrasp.hand("panda")
    box = _box((20.0, 30.0, 60.0), (0.0, offset, 110.0))  # 30 mm across the jaws, tall enough for the pads
    tester = sqgrasp.GraspTester(hand, box)
    r = tester.test_pose(np.eye(4), 0.0)
    assert r.ok, r.status
    assert set(r.links_in_contact) >= {"panda_leftfinger", "panda_rightfinger"}
    left, right = _pad_faces(hand, r)
    # The jaws close each on its own face: the pad faces end at the box's faces, within the contact gap.
    assert 0.0 <= left - (offset + 15.0) <= 0.2 and 0.0 <= (offset - 15.0) - right <= 0.2, (left, right)


def test_parallel_jaw_gives_antipodal_contacts_on_a_sphere() -> None:
    import trimesh

    hand = sqgrasp.hand("panda")
    # 72 mm across (the jaws open to 80): the approach stops on the palm face (z = 66 mm) with the sphere's
    # equator at z = 102, between the fingertip pads (z 94-113), where a vertical pad touches a sphere.
    s = trimesh.creation.icosphere(subdivisions=5, radius=36.0)
    tester = sqgrasp.GraspTester(hand, sqgrasp.Mesh(np.asarray(s.vertices) + [0, 0, 150.0], np.asarray(s.faces)))
    r = tester.test_pose(np.eye(4), 0.0)
    assert r.ok, r.status
    links = np.asarray(r.contact_links)
    assert (links == 1).sum() == 1 and (links == 2).sum() == 1  # one contact per jaw (and the palm's)
    left = r.contact_normals[links == 1][0]
    right = r.contact_normals[links == 2][0]
    cos = float(left @ right / np.linalg.norm(left) / np.linalg.norm(right))
    assert cos <= math.cos(math.radians(179.0)), math.degrees(math.acos(cos))


def test_prismatic_joints_stop_at_their_limit_or_on_each_other() -> None:
    urdf = HANDS / SHIPPED["panda"]
    config = json.loads(urdf.with_name(urdf.stem + ".sqgrasp.json").read_text())
    # A post beside the jaws' path (they are 22 mm wide in x): the palm lands on it, the jaws close on nothing.
    plate = _box((8.0, 8.0, 40.0), (23.0, 0.0, 100.0))
    # The shipped Panda's fingers collide with each other: they stop where their pads meet, not through.
    panda = sqgrasp.hand("panda")
    r = sqgrasp.GraspTester(panda, plate).test_pose(np.eye(4), 0.0)
    left, right = _pad_faces(panda, r)
    assert 0.0 <= left - right <= 0.2 and r.dofs[0] < 40.0, (left, right, r.dofs)
    # Without that pair they close to the joints' limit exactly (value 0 mm each, DOF 40 mm) and stop there.
    config["self_collision"] = {"rule": "graspit", "disable": [["panda_leftfinger", "panda_rightfinger"]]}
    free = sqgrasp.load_hand(urdf, config=config)
    r = sqgrasp.GraspTester(free, plate).test_pose(np.eye(4), 0.0)
    assert r.dofs[0] == pytest.approx(40.0, abs=1e-9)
    np.testing.assert_allclose(r.joints, [-40.0, -40.0], atol=1e-9)  # q = -c; the joint's value q + 40 is 0
    assert not ({"panda_leftfinger", "panda_rightfinger"} & set(r.links_in_contact))


# --- convex decomposition -------------------------------------------------------------------------------


def _l_prism() -> tuple[np.ndarray, np.ndarray]:
    p = np.array([[0, 0], [60, 0], [60, 20], [20, 20], [20, 50], [0, 50]], dtype=np.float64)
    n = len(p)
    v = np.vstack([np.column_stack([p, np.zeros(n)]), np.column_stack([p, np.full(n, 15.0)])])
    f = []
    for k in range(n - 2):  # caps: a fan from the reflex corner (20, 20) covers the L
        a, b = (3 + 1 + k) % n, (3 + 2 + k) % n
        f += [[3, b, a], [n + 3, n + a, n + b]]
    for i in range(n):
        j = (i + 1) % n
        f += [[i, j, n + j], [i, n + j, n + i]]
    return v, np.array(f)


def _winding(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Generalised winding number (van Oosterom-Strackee): ~1 inside a closed outward mesh, ~0 outside."""
    a, b, c = (v[f[:, k]][None] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
    det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pfi,pfi->pf", a, b) * lc + np.einsum("pfi,pfi->pf", b, c) * la \
        + np.einsum("pfi,pfi->pf", c, a) * lb
    return np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)


def test_decomposition_parts_are_convex_and_fill_the_mesh(tmp_path: Path, monkeypatch) -> None:
    pytest.importorskip("coacd")
    from scipy.spatial import ConvexHull

    monkeypatch.setenv("SQGRASP_CACHE_DIR", str(tmp_path))
    v, f = _l_prism()
    parts = convex_parts(v, f, "auto")
    assert len(parts) >= 2  # an L is not convex: "auto" decomposes it
    for pv, pf in parts:
        hull = ConvexHull(pv)
        assert len(hull.vertices) == len(pv)  # every vertex on the hull
        a, b, c = (pv[pf[:, k]] for k in range(3))
        own = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
        assert own == pytest.approx(hull.volume, rel=1e-9)  # outward and closed, the hull itself
    rng = np.random.default_rng(3)
    pts = rng.uniform(v.min(axis=0), v.max(axis=0), size=(4000, 3))
    inside_mesh = _winding(pts, v, f) > 0.5
    inside_parts = np.zeros(len(pts), dtype=bool)
    for pv, _ in parts:
        eq = ConvexHull(pv).equations
        inside_parts |= (pts @ eq[:, :3].T + eq[:, 3] <= 1e-9).all(axis=1)
    union = inside_parts.sum() / inside_mesh.sum()
    assert abs(union - 1.0) <= 0.03, union
    assert (inside_mesh & ~inside_parts).sum() <= 0.03 * inside_mesh.sum()
    assert list(tmp_path.glob("convex/*.npz"))  # cached, keyed by the mesh
    again = convex_parts(v, f, "auto")
    assert all(np.array_equal(x[0], y[0]) for x, y in zip(parts, again))


def test_convex_mesh_is_its_own_hull_and_modes_are_checked() -> None:
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=1, radius=5.0)
    (pv, _), = convex_parts(m.vertices, m.faces, "auto")
    assert len(pv) == len(m.vertices)
    with pytest.raises(ValueError, match="mode = 'convex' is unknown: allowed 'auto', 'hull', 'decompose'"):
        convex_parts(m.vertices, m.faces, "convex")
    with pytest.raises(ValueError, match="spans no volume"):
        convex_hull(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float))


# --- bad URDFs --------------------------------------------------------------------------------------------

_GOOD = """<robot name="jaw">
  <link name="palm"><collision><geometry><box size="0.04 0.08 0.02"/></geometry></collision></link>
  <link name="left"><collision><geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <link name="right"><collision><geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <joint name="j1" type="prismatic"><parent link="palm"/><child link="left"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0" upper="0.03" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="prismatic"><parent link="palm"/><child link="right"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="0" upper="0.03" effort="1" velocity="1"/>
    <mimic joint="j1"/>
  </joint>
</robot>"""

_CONFIG = {"dofs": [{"name": "close", "joint": "j1", "close": "decrease"}]}


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "hand.urdf"
    p.write_text(text)
    return p


def test_small_urdf_converts_with_mm_and_mimic(tmp_path: Path) -> None:
    hand = sqgrasp.load_hand(_write(tmp_path, _GOOD), config=_CONFIG)
    assert hand.link_names == ["palm", "left", "right"] and hand.dof_units == ["mm"]
    poses = hand.link_poses([10.0])  # closed 10 mm from 30 mm open: each jaw at 20 mm
    np.testing.assert_allclose(poses[1][:3, 3], [0.0, 20.0, 30.0], atol=1e-12)
    np.testing.assert_allclose(poses[2][:3, 3], [0.0, -20.0, 30.0], atol=1e-12)


@pytest.mark.parametrize("edit, kwargs, message", [
    (('<child link="left"/>', '<child link="lefty"/>'), {}, r"joint 'j1': its child link 'lefty' is not a link"),
    (("</robot>", '<joint name="j3" type="fixed"><parent link="left"/><child link="palm"/></joint></robot>'), {},
     r"URDF .* has a cycle: every link has a parent joint"),
    (("</robot>", '<joint name="j3" type="fixed"><parent link="left"/><child link="right"/></joint></robot>'), {},
     r"joint 'j3': link 'right' already has the parent joint 'j2'"),
    ((None, None), {"base_link": "wrist"}, r"base_link: 'wrist' is not a link of the URDF"),
    (('<origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>', '<origin xyz="0 nan 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>'),
     {}, r"joint 'j1' origin: expected a finite origin"),
    ((None, None), {"config": {"dofs": [{"name": "close", "joint": "j1", "velocity": 0}]}}, r"no DOF closes"),
    ((None, None), {"config": {"dofs": [{"name": "close", "joint": "j3"}]}},
     r"config dofs\[0\]\.joint: 'j3' is not a moving joint"),
    (('<mimic joint="j1"/>', '<mimic joint="j7"/>'), {}, r"joint 'j2' mimic: follows 'j7'"),
])
def test_bad_urdfs_are_refused_naming_the_element(tmp_path: Path, edit, kwargs, message) -> None:
    text = _GOOD if edit[0] is None else _GOOD.replace(edit[0], edit[1], 1)
    kwargs = {"config": _CONFIG, **kwargs}
    with pytest.raises(ValueError, match=message):
        hand_file_from_urdf(_write(tmp_path, text), **kwargs)


def test_load_hand_refuses_mjcf_and_config_for_json(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="MJCF hands are not read yet"):
        sqgrasp.load_hand(tmp_path / "hand.xml")
    with pytest.raises(ValueError, match="base_link and config are for URDF hands"):
        sqgrasp.load_hand(barrett_file(), config={})


def test_cli_takes_a_hand_by_name_or_file(tmp_path: Path, capsys) -> None:
    import trimesh

    from sqgrasp.cli import main

    obj = tmp_path / "ball.stl"
    trimesh.creation.icosphere(subdivisions=3, radius=0.025).export(obj)  # 50 mm, in metres
    assert main(["test", str(obj), "--units", "m", "--grasps", "20", "--hand", "panda", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    same = sqgrasp.GraspTester(sqgrasp.hand("panda"), sqgrasp.load_mesh(obj, units="m"))
    from sqgrasp.cli.object_commands import random_grasps

    batch = same.test_many(*random_grasps(sqgrasp.load_mesh(obj, units="m"), 20, 0))
    assert info["force_closure"] == int(np.count_nonzero(batch.quality > 0))
    assert all(b["spread_deg"] is None for b in info["best"])  # a jaw has no spread
    saved = sqgrasp.hand("robotiq_2f85").save(tmp_path / "gripper.json")
    assert main(["test", str(obj), "--units", "m", "--grasps", "5", "--hand", str(saved)]) == 0
    assert main(["test", str(obj), "--units", "m", "--hand", "pandas"]) == 2
    assert "--hand 'pandas' is neither a known hand (allegro, barrett, panda, robotiq_2f85) nor a file" in \
        capsys.readouterr().err


def test_a_dataset_with_another_hand_records_it_and_matches_its_tester(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    from sqgrasp.sampling import grid_protocol

    protocol = grid_protocol([(1.0, 1.0)], etas=[0.0, 0.7], omegas=[0.4], n_per_position=4, seed=5, name="jaw",
                             extent=60.0)
    sqgrasp.generate(protocol, tmp_path / "jaw", workers=0, progress=False, resolution=13, hand="panda")
    manifest = json.loads((tmp_path / "jaw" / "manifest.json").read_text())
    assert manifest["config"]["hand"]["name"] == "panda"
    assert manifest["config"]["hand"]["link_names"] == sqgrasp.hand("panda").link_names
    rows = sqgrasp.load_dataset(tmp_path / "jaw").to_pydict()
    grasps = protocol.sample()
    order = np.lexsort((grasps.chunk_index, grasps.chunk_id))
    got = np.lexsort((np.asarray(rows["chunk_index"]), np.asarray(rows["chunk_id"])))
    sq = sqgrasp.Superquadric(1.0, 1.0, extent=60.0)
    tester = sqgrasp.GraspTester.for_object(sqgrasp.hand("panda"), sq, resolution=13)
    batch = tester.test_many(grasps.points, grasps.normals, grasps.roll, grasps.spread)
    np.testing.assert_array_equal(np.asarray(rows["quality"])[got], batch.quality[order])
    assert np.count_nonzero(batch.quality > 0) > 0  # the 60 mm ball is the jaw's to hold
    with pytest.raises(ValueError, match="hand = 'pandas' is neither a shipped hand"):
        sqgrasp.generate(protocol, tmp_path / "x", workers=0, progress=False, hand="pandas")


_FINGER = """<robot name="finger">
  <link name="palm"><collision><geometry><box size="0.04 0.04 0.01"/></geometry></collision></link>
  <link name="p1"><collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <link name="p2"><collision><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.005" length="0.03"/></geometry>
    </collision></link>
  <joint name="a" type="revolute"><parent link="palm"/><child link="p1"/><origin xyz="0 0 0.01"/><axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.5" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="p1"/><child link="p2"/><origin xyz="0 0 0.04"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.6" effort="1" velocity="1"/></joint>
</robot>"""


def test_a_synergy_dof_drives_its_joints_at_their_ratios(tmp_path: Path) -> None:
    path = _write(tmp_path, _FINGER)
    hand = sqgrasp.load_hand(path, config={"dofs": [{"name": "curl", "joints": {"a": 1.0, "b": 0.5},
                                                       "open": {"a": 0.0}}]})
    assert hand.dof_names == ["curl"] and hand.joint_names == ["a", "b"]
    # a opens at 0 (given), b at its lower limit 0; b's span 0.6 / 0.5 = 1.2 < a's 1.5 limits the DOF
    np.testing.assert_allclose(hand.dof_limits, [[0.0, 1.2]], atol=1e-12)
    np.testing.assert_allclose(hand.joint_values([0.8]), [0.8, 0.4], atol=1e-15)
    with pytest.raises(ValueError, match=r"config dofs\[1\]: joint 'b' is driven by DOF 'curl' already"):
        hand_file_from_urdf(path, config={"dofs": [{"name": "curl", "joints": {"a": 1.0, "b": 0.5}},
                                                   {"name": "tip", "joint": "b"}]})
    with pytest.raises(ValueError, match=r"config dofs\[0\]\.joints\.b: ratio 0"):
        hand_file_from_urdf(path, config={"dofs": [{"name": "curl", "joints": {"a": 1.0, "b": 0}}]})
