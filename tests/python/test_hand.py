"""Hand API: the Barrett hand from Python (kinematics against graspit-facts.md §1.4, coupling,
meshes, materials), a second hand file, and the ValueErrors of bad files and bad arguments."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Hand, Mesh, barrett_hand, load_hand

TWO_FINGER = Path(__file__).resolve().parents[1] / "cpp" / "data" / "two_finger.json"
PARALLEL_JAW = Path(__file__).resolve().parents[1] / "cpp" / "data" / "parallel_jaw.json"
BARRETT = Path(sqgrasp.__file__).resolve().parent / "data" / "hands" / "barrett.json"
LINKS = ["palm", "finger1_knuckle", "finger1_proximal", "finger1_distal", "finger2_knuckle", "finger2_proximal",
         "finger2_distal", "thumb_proximal", "thumb_distal"]


def deg(*values: float) -> np.ndarray:
    return np.radians(np.array(values, dtype=float))


def test_barrett_names_limits_materials() -> None:
    h = barrett_hand()
    assert isinstance(h, Hand) and h is barrett_hand()
    assert h.dof_names == ["spread", "finger1", "finger2", "thumb"]
    assert h.dof_types == ["rigid", "breakaway", "breakaway", "breakaway"]
    np.testing.assert_allclose(np.degrees(h.dof_limits), [[0, 180], [0, 144], [0, 144], [0, 144]], atol=1e-9)
    with pytest.raises(ValueError):
        h.dof_limits[0, 0] = 1.0  # read-only
    np.testing.assert_array_equal(h.close_velocities, [0, 1, 1, 1])
    assert h.link_names == LINKS
    assert h.link_materials == ["rubber" if "distal" in n else "plastic" for n in LINKS]
    np.testing.assert_array_equal(h.approach_direction, [0, 0, 1])
    assert (0, 1) not in h.self_collision_pairs and (0, 2) in h.self_collision_pairs
    assert h._core.num_joints == 8


def test_friction_per_link_for_every_material() -> None:
    h = barrett_hand()
    assert sqgrasp.MATERIALS == ("frictionless", "glass", "metal", "plastic", "wood", "rubber", "stone")
    for material in sqgrasp.MATERIALS:
        mu = h.friction(material)
        want = [sqgrasp.static_friction(m, material) for m in h.link_materials]
        np.testing.assert_array_equal(mu, want)
    np.testing.assert_array_equal(h.friction("metal"), [0.2, 0.2, 0.2, 1.0, 0.2, 0.2, 1.0, 0.2, 1.0])
    assert sqgrasp.static_friction("plastic", "plastic") == 0.3
    assert sqgrasp.static_friction("rubber", "stone") == sqgrasp.static_friction("stone", "rubber") == 1.5
    assert sqgrasp.static_friction("frictionless", "rubber") == 0.0
    with pytest.raises(ValueError, match='"steel" is unknown'):
        h.friction("steel")
    with pytest.raises(TypeError):
        sqgrasp.static_friction(3, "metal")


@pytest.mark.parametrize("f, joint, tip", [
    (0, (0, -119.7, 5.1), (0, -158.6, 44.0)),
    (60, (0, -79.6, 62.4), (0, -48.0, 107.5)),
    (120, (0, -9.8, 56.3), (0, 40.0, 33.1)),
    (144, (0, 10.0, 35.1), (0, 40.0, -11.1)),
])
def test_link_poses_match_facts_table(f: float, joint: tuple, tip: tuple) -> None:
    h = barrett_hand()
    poses = h.link_poses(deg(0, f, f, f))
    assert poses.shape == (9, 4, 4)
    np.testing.assert_allclose(poses[7, :3, 3], joint, atol=0.1)
    np.testing.assert_allclose(poses[8, :3, 3], tip, atol=0.1)
    np.testing.assert_allclose(poses[2, :3, 3], (25, -joint[1], joint[2]), atol=0.1)
    np.testing.assert_allclose(poses[6, :3, 3], (-25, -tip[1], tip[2]), atol=0.1)
    np.testing.assert_array_equal(poses[0], np.eye(4))


def test_spread_and_palm_pose() -> None:
    h = barrett_hand()
    p = h.link_poses(deg(60, 0, 0, 0))
    np.testing.assert_allclose(p[1, :3, 3], (25 + 50 * np.sin(np.pi / 3), 25, -1), atol=1e-9)
    np.testing.assert_allclose(p[4, :3, 3], (-25 - 50 * np.sin(np.pi / 3), 25, -1), atol=1e-9)
    c, s = np.cos(0.4), np.sin(0.4)
    palm = np.array([[c, -s, 0, 10], [s, c, 0, -5], [0, 0, 1, 30], [0, 0, 0, 1]])
    q = deg(20, 30, 40, 50)
    np.testing.assert_allclose(h.link_poses(q, palm), palm @ h.link_poses(q), atol=1e-9)


def test_joint_values_follow_the_coupling() -> None:
    h = barrett_hand()
    j = h.joint_values(deg(30, 90, 60, 144))
    np.testing.assert_allclose(np.degrees(j), [30, 90, 30, 30, 60, 20, 144, 48], atol=1e-6)


def test_breakaway_state_from_python() -> None:
    core = barrett_hand()._core
    s = core.initial_state(deg(0, 0, 0, 0))
    core.advance(s, deg(0, 40, 40, 40))
    core.stop_from_link(s, LINKS.index("thumb_proximal"))
    core.advance(s, deg(0, 90, 90, 90))
    np.testing.assert_allclose(np.degrees(s.joints[6:]), [40, 30], atol=1e-6)
    assert s.breakaway[6] and not s.breakaway[7] and s.stopped[6]
    core.stop_from_link(s, LINKS.index("thumb_distal"))
    assert not core.dof_can_close(s, 3) and core.dof_can_close(s, 1)


def test_link_meshes_closed_convex_parts_and_boxes() -> None:
    h = barrett_hand()
    meshes, parts = h.link_meshes(), h.link_parts()
    assert len(meshes) == len(parts) == 9
    for name, mesh, pieces in zip(h.link_names, meshes, parts):
        assert isinstance(mesh, Mesh) and mesh.is_closed, name
        assert sum(len(p.faces) for p in pieces) == len(mesh.faces) <= 400
        for p in pieces:
            assert p.is_closed
            tri = p.vertices[p.faces]
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            side = np.einsum("fk,vk->fv", n, p.vertices) - np.einsum("fk,fk->f", n, tri[:, 0])[:, None]
            assert side.max() < 1e-9, f"{name}: a part is not convex"
    boxes = {"palm": ([-44.5, -64.4, -82.9], [44.5, 44.5, 12.8]),
             "finger1_knuckle": ([-61.9, -33.5, -12.4], [14.4, 13.8, 12.4]),
             "thumb_proximal": ([-84.0, -11.75, -9.5], [7.7, 15.0, 9.35]),
             "finger2_distal": ([-65.5, -9.1, -11.5], [2.0, 10.7, 11.5])}
    for name, (lo, hi) in boxes.items():
        v = meshes[h.link_names.index(name)].vertices
        np.testing.assert_allclose(v.min(0), lo, atol=2.0, err_msg=name)
        np.testing.assert_allclose(v.max(0), hi, atol=2.0, err_msg=name)
    assert abs(meshes[3].vertices[:, 1].max() - 10.73) <= 0.1
    world = h.world_meshes(deg(0, 0, 0, 0))
    assert world[0].vertices[:, 2].max() == pytest.approx(12.8)  # the thumb's knuckle block


def test_second_hand_file_loads_and_moves() -> None:
    h = load_hand(TWO_FINGER)
    assert h.name == "two_finger" and h.num_dofs == 2 and h.num_links == 5
    np.testing.assert_allclose(np.degrees(h.dof_limits), [[0, 90], [0, 90]])
    p = h.link_poses(deg(30, 0))
    np.testing.assert_allclose(p[2, :3, 3], (-20 + 70 * np.sin(np.pi / 6), 0, 70 * np.cos(np.pi / 6)), atol=1e-9)
    np.testing.assert_allclose(p[4, :3, 3], (20 - 70 * np.sin(np.pi / 6), 0, 70 * np.cos(np.pi / 6)), atol=1e-9)
    np.testing.assert_allclose(np.degrees(h.joint_values(deg(30, 60))), [-30, -30, 30, 30])
    assert h.link_materials == ["metal", "wood", "rubber", "wood", "rubber"]


def test_parallel_jaw_prismatic_joints_and_mm_dof(tmp_path: Path) -> None:
    # Hand file version 2: two prismatic jaws with opposite axes on one DOF in mm.
    h = load_hand(PARALLEL_JAW)
    assert h.joint_names == ["left_jaw_joint", "right_jaw_joint"]
    assert h.joint_types == ["prismatic", "prismatic"]
    assert h.dof_units == ["mm"]
    np.testing.assert_array_equal(h.dof_limits, [[0.0, 45.0]])
    np.testing.assert_array_equal(h.joint_values([12.5]), [12.5, 12.5])
    palm = np.eye(4)
    palm[:3, 3] = (1.0, 2.0, 3.0)
    p = h.link_poses([12.5], palm)
    # left: base x = -50, axis +x; right: origin x = +50, axis -x; both moved 12.5 mm inward.
    np.testing.assert_allclose(p[1, :3, 3], (1.0 - 50.0 + 12.5, 2.0, 3.0), atol=1e-12)
    np.testing.assert_allclose(p[2, :3, 3], (1.0 + 50.0 - 12.5, 2.0, 3.0), atol=1e-12)
    np.testing.assert_allclose(p[1:, :3, :3], np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-15)
    with pytest.raises(ValueError, match=r"dofs\[0\] \(close\) = 50 mm is out of range: allowed 0 <= dofs\[0\] <= 45 mm"):
        h.link_poses([50.0])
    # The new fields need version 2, and say so by name.
    (tmp_path / "v1.json").write_text(PARALLEL_JAW.read_text().replace('"version": 2', '"version": 1'))
    with pytest.raises(ValueError, match=r'dofs\[0\]\.unit: this field needs "version": 2'):
        load_hand(tmp_path / "v1.json")
    # The Barrett is all DH joints in rad.
    b = barrett_hand()
    assert b.joint_types == ["dh"] * 8 and b.dof_units == ["rad"] * 4
    assert b.joint_names[0] == "finger1_joint1" and len(set(b.joint_names)) == 8


@pytest.mark.parametrize("dofs, match", [
    ([0.0, 0.0, 0.0], r"dofs must have shape \(4,\)"),
    ([0.0, np.nan, 0.0, 0.0], "dofs must be finite"),
    ([0.0, 3.0, 0.0, 0.0], r"dofs\[1\] \(finger1\) = 3 rad .* out of range"),
    ([60.0, 0.0, 0.0, 0.0], r"dofs\[0\] \(spread\) = 60 rad \(3437.75 deg\)"),
])
def test_bad_dofs(dofs: list, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        barrett_hand().link_poses(dofs)


@pytest.mark.parametrize("pose, match", [
    (np.eye(3), r"palm_pose must have shape \(4, 4\)"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "not a proper rotation"),
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "det = -1"),
    (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "last row"),
    (np.full((4, 4), np.inf), "palm_pose must be finite"),
])
def test_bad_palm_pose(pose: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        barrett_hand().link_poses(np.zeros(4), pose)


def _mutated(tmp_path: Path, change) -> Path:
    doc = json.loads(BARRETT.read_text())
    change(doc)
    path = tmp_path / "hand.json"
    path.write_text(json.dumps(doc))
    return path


def _set(path: list, value):
    def change(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return change


def _delete(path: list):
    def change(doc):
        node = doc
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]
    return change


@pytest.mark.parametrize("change, match", [
    (_set(["chains", 1, "joints", 0, "a"], "x"), r'chains\[1\]\.joints\[0\]\.a: expected a number, got "x"'),
    (_delete(["chains", 0, "joints", 2, "alpha_deg"]), r"chains\[0\]\.joints\[2\]\.alpha_deg: missing required field"),
    (_set(["dofs", 3, "name"], "finger3"), r'chains\[2\]\.joints\[0\]\.dof: DOF "thumb" is not in dofs'),
    (lambda d: d["dofs"].append({"name": "wrist", "type": "rigid", "min_deg": 0, "max_deg": 1, "close_velocity": 0}),
     r'dofs\[4\]: DOF "wrist" is driven by no joint'),
    (_set(["dofs", 0, "min_deg"], 200), r"dofs\[0\]: min_deg = 200 > max_deg = 180"),
    (_set(["chains", 2, "joints", 1, "link", "material"], "steel"),
     r'chains\[2\]\.joints\[1\]\.link\.material: material = "steel" is unknown: allowed "frictionless"'),
    (_set(["palm", "parts", 0, "segments"], 2), r"palm\.parts\[0\]: segments = 2 is out of range"),
    (_set(["self_collision", "enable"], [["palm", "palm"]]), r"self_collision\.enable\[0\]: expected two different"),
    (_set(["chains", 0, "base"], [{"rotate_deg": 90}]), r"chains\[0\]\.base\[0\]\.axis: missing required field"),
    (_set(["chains", 0, "joints", 0, "min_deg"], "0"), r'chains\[0\]\.joints\[0\]\.min_deg: expected a number, got "0"'),
])
def test_bad_files_name_the_field(tmp_path: Path, change, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_hand(_mutated(tmp_path, change))


def test_bad_json_and_paths(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x",')
    with pytest.raises(ValueError, match="invalid JSON"):
        load_hand(bad)
    with pytest.raises(ValueError, match="is not a readable file"):
        load_hand(tmp_path / "missing.json")
    with pytest.raises(TypeError):
        load_hand(3)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        Hand("barrett")
