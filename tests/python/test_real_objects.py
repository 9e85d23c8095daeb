"""Real objects: open meshes, triangle soups, units, objects anywhere in space, real meshes from a package
that ships them (pybullet_data, the optional test extra), file loading (meshes, scenes, URDF, SDF, point
clouds) and the refusals."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import trimesh

import sqgrasp
from reference_geometry import point_triangle_distance, segments_cross_triangles
from sqgrasp import MeshObject, load_mesh, load_points
from sqgrasp.shapes import Superquadric
from sqgrasp.tester import STATUS_NAMES


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


def _cut_cap(mesh, fraction: float = 0.7):
    """The faces of `mesh` whose centroid lies below `fraction` of its top: a sphere missing its cap."""
    v, f = mesh.vertices, mesh.faces
    keep = v[f].mean(axis=1)[:, 2] < fraction * v[:, 2].max()
    return v, f[keep]


def _grasps_below(sq, count: int, seed: int, top_eta: float = -0.9):
    rng = np.random.default_rng(seed)
    eta, omega = rng.uniform(-math.pi / 2, top_eta, count), rng.uniform(-math.pi, math.pi, count)
    return sq.surface_point(eta, omega), sq.normal(eta, omega), rng.uniform(0, 2 * math.pi, count), \
        rng.uniform(0, math.pi / 2, count)


def _same_batches(a, b, tol: float) -> None:
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.quality, b.quality, atol=tol, rtol=0)
    np.testing.assert_allclose(a.dofs, b.dofs, atol=tol, rtol=0)
    np.testing.assert_array_equal(a.num_contacts, b.num_contacts)


def test_an_open_sphere_grasps_like_the_closed_one_away_from_the_hole(hand) -> None:
    sq = Superquadric(1.0, 1.0)
    closed = sqgrasp.GraspTester(hand, sq.mesh(40))
    v, f = _cut_cap(sq.mesh(40))
    obj = MeshObject((v, f), center=closed.object_center, torque_scale=closed.object_max_radius)
    assert not obj.is_closed and obj.input_report.boundary_edges > 0 and obj.center_source == "given"
    opened = sqgrasp.GraspTester(hand, obj)
    assert not opened.object_is_solid and closed.object_is_solid
    p, n, r, s = _grasps_below(sq, 40, seed=0)
    a, b = closed.test_many(p, n, r, s, contacts=True), opened.test_many(p, n, r, s, contacts=True)
    assert np.count_nonzero(a.quality > 0) > 20
    _same_batches(a, b, 1e-9)
    # the contact normals of the open mesh face the hand as the closed mesh's do
    np.testing.assert_allclose(a.contacts["normal"], b.contacts["normal"], atol=1e-9)
    # by default an open mesh's centre is its surface centroid, shifted away from the hole, and says so
    default = MeshObject((v, f))
    assert default.center_source == "surface" and default.center_of_mass()[2] < -5.0


def test_a_hand_started_inside_an_open_mesh_is_in_collision(hand) -> None:
    big = Superquadric(1.0, 1.0, extent=1000.0).mesh(30)  # the open hand fits inside, touching nothing
    v, f = _cut_cap(big)
    for faces in (big.faces, f):
        tester = sqgrasp.GraspTester(hand, (v, faces), max_backoff=0.0)
        assert tester.test_pose(np.eye(4), 0.0).status == "start_in_collision"
    # outside, the same tester grasps
    tester = sqgrasp.GraspTester(hand, (v, f), max_backoff=0.0)
    assert tester.test_pose(_translation(0, 0, -700.0), 0.0).status != "start_in_collision"


def _translation(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def test_a_triangle_soup_gives_the_indexed_meshs_results(hand) -> None:
    sq = Superquadric(0.6, 0.5)
    mesh = sq.mesh(25)
    rng = np.random.default_rng(4)
    order = rng.permutation(len(mesh.faces))
    soup_v = mesh.vertices[mesh.faces[order]].reshape(-1, 3)
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    soup = sqgrasp.Mesh(soup_v, soup_f)
    assert soup.check().components == len(mesh.faces) and not soup.check().ok
    indexed, from_soup = sqgrasp.GraspTester(hand, mesh), sqgrasp.GraspTester(hand, soup)
    assert from_soup.repairs.merged_vertices == len(soup_v) - len(mesh.vertices)
    assert from_soup.object_is_solid  # the merge closed it again
    np.testing.assert_allclose(from_soup.object_center, indexed.object_center, atol=1e-9)
    p, n, r, s = _grasps_below(sq, 30, seed=1, top_eta=math.pi / 2)
    _same_batches(indexed.test_many(p, n, r, s), from_soup.test_many(p, n, r, s), 1e-9)


def test_units_give_identical_results_and_mm_for_metres_warns(hand) -> None:
    sq = Superquadric(1.0, 0.3)
    mesh = sq.mesh(20)
    p, n, r, s = _grasps_below(sq, 20, seed=2, top_eta=math.pi / 2)
    by_units = {u: MeshObject((mesh.vertices / k, mesh.faces), units=u) for u, k in (("mm", 1), ("cm", 10), ("m", 1000))}
    outs = {u: sqgrasp.GraspTester(hand, o).test_many(p, n, r, s) for u, o in by_units.items()}
    assert np.count_nonzero(outs["mm"].quality > 0) > 5
    for u in ("cm", "m"):
        _same_batches(outs["mm"], outs[u], 1e-9)
    same = MeshObject((mesh.vertices / 1000, mesh.faces), scale=1000.0)
    _same_batches(outs["mm"], sqgrasp.GraspTester(hand, same).test_many(p, n, r, s), 1e-9)
    with pytest.warns(UserWarning, match=r"largest extent is 0.18 mm.*pass units='m' \(-> 180 mm\)"):
        sqgrasp.GraspTester(hand, (mesh.vertices / 1000, mesh.faces))
    with pytest.warns(UserWarning, match=r"largest extent is 1.8e\+05 mm"):
        sqgrasp.GraspTester(hand, MeshObject(mesh, units="m"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sqgrasp.GraspTester(hand, (mesh.vertices / 1000, mesh.faces), units="m")


def test_objects_anywhere_in_space(hand) -> None:
    sq = Superquadric(0.6, 0.5)
    mesh = sq.mesh(20)
    angle, axis = 0.7, np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, (2500.0, -1200.0, 800.0)
    here, there = MeshObject(mesh), MeshObject(mesh, pose=pose)
    p, n, r, s = _grasps_below(sq, 20, seed=5, top_eta=math.pi / 2)
    a = sqgrasp.GraspTester(hand, here).test_many(p, n, r, s)
    assert np.count_nonzero(a.quality > 0) > 5
    moved = sqgrasp.GraspTester(hand, MeshObject(mesh, pose=_translation(2500.0, -1200.0, 800.0)))
    _same_batches(a, moved.test_many(p + (2500.0, -1200.0, 800.0), n, r, s), 1e-7)
    # turned as well: the same palm poses, carried by the object's pose (a roll is measured in the world
    # frame, so grasps by (point, normal, roll) would not be the same grasps). The kinematics are the same;
    # the epsilon is not quite: GraspIt!'s friction pyramid takes its tangent edges from a world-frame
    # basis of each normal, so an 8-edge pyramid turns with the world (kept for the paper's numbers).
    t_here, t_there = sqgrasp.GraspTester(hand, here), sqgrasp.GraspTester(hand, there)
    for i in range(0, 20, 4):
        start = a.palm_pose[i] @ _translation(0.0, 0.0, -30.0)
        x = t_here.test_pose(start, s[i])
        y = t_there.test_pose(pose @ start, s[i])
        assert x.status == y.status and np.allclose(x.dofs, y.dofs, atol=1e-7)
        assert abs(x.quality - y.quality) <= 0.15 * max(x.quality, y.quality)
        np.testing.assert_allclose(y.contact_positions, x.contact_positions @ rot.T + pose[:3, 3], atol=1e-6)
        np.testing.assert_allclose(y.palm_pose, pose @ x.palm_pose, atol=1e-7)


# ----------------------------------------------------------------------------------------------------
# Real meshes, from pybullet_data (pybullet's bundled data, zlib; see third_party/README.md)

REAL = [  # (file, units, scale): visual meshes as shipped (most open, several pieces) and URDF objects
    ("duck.obj", "m", 0.1), ("bunny.obj", "m", 0.1), ("soccerball.obj", "m", 0.2), ("lego/lego.obj", "m", 0.5),
    ("torus/torus_textured.obj", "m", 0.1), ("objects/mug.obj", "m", 1.0), ("sphere_smooth.obj", "m", 0.05),
    ("l_finger.stl", "m", 1.0), ("teddy_vhacd.urdf", None, None), ("random_urdfs/000/000.urdf", None, None),
    ("random_urdfs/001/001.urdf", None, None), ("tray/traybox.urdf", None, 0.3),
]


def _pybullet_file(name: str) -> str:
    data = pytest.importorskip("pybullet_data", reason="real meshes come from pybullet_data: pip install 'sqgrasp[test]'")
    import os

    return os.path.join(data.getDataPath(), name)


def _deepest_crossing(hand, obj_tris: np.ndarray, result) -> float:
    """How far the hand's edges reach into the object where they cross its surface, measured
    independently: for each hand edge crossing an object triangle, the nearer endpoint's distance to
    the object surface (0 when nothing crosses)."""
    poses = hand.link_poses_from_joints(result.joints, result.palm_pose)
    tri_lo, tri_hi = obj_tris.min(axis=1), obj_tris.max(axis=1)
    deepest = 0.0
    for mesh, pose in zip(hand.link_meshes(), poses):
        t = (mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[mesh.faces]
        lo, hi = t.reshape(-1, 3).min(axis=0) - 1e-6, t.reshape(-1, 3).max(axis=0) + 1e-6
        near_tris = np.all(tri_hi >= lo, axis=1) & np.all(tri_lo <= hi, axis=1)
        if not near_tris.any():
            continue
        tris, t_lo, t_hi = obj_tris[near_tris], tri_lo[near_tris], tri_hi[near_tris]
        edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e_lo, e_hi = edges.min(axis=1), edges.max(axis=1)
        near = np.all(e_hi >= t_lo.min(axis=0), axis=1) & np.all(e_lo <= t_hi.max(axis=0), axis=1)
        for e, a, b in zip(edges[near], e_lo[near], e_hi[near]):
            cand = tris[np.all(t_hi >= a, axis=1) & np.all(t_lo <= b, axis=1)]
            if len(cand) and segments_cross_triangles(e[:1], e[1:], cand):
                deepest = max(deepest, float(point_triangle_distance(e, obj_tris).min()))
    return deepest


def test_real_meshes_run_without_crash_refusal_or_penetration(hand) -> None:
    counts = {}
    for name, units, scale in REAL:
        obj = load_mesh(_pybullet_file(name), units=units, scale=scale)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # each is sized for the hand: no units warning
            tester = sqgrasp.GraspTester(hand, obj)
        points, normals = obj.sample_surface(200, seed=7)
        rng = np.random.default_rng(8)
        batch = tester.test_many(points, normals, rng.uniform(0, 2 * math.pi, 200), rng.uniform(0, math.pi / 2, 200))
        counts[name] = np.bincount(batch.status, minlength=len(STATUS_NAMES))
        assert counts[name].sum() == 200 and counts[name][STATUS_NAMES.index("invalid_input")] == 0, name
        assert np.all(np.isfinite(batch.quality)) and np.all(batch.quality >= 0), name
        assert counts[name][0] > 0, (name, counts[name])
        tris = tester.mesh.vertices[tester.mesh.faces]
        for i in np.flatnonzero(batch.status == 0)[:4]:  # the independent check is brute force: a sample
            assert _deepest_crossing(hand, tris, _Result(batch, i)) <= 0.05, (name, i)
        if name == "duck.obj":  # the check can fail: the palm pushed 3 mm further in is caught
            i = int(np.flatnonzero((batch.status == 0) & (batch.link_mask & 1 == 1))[0])
            pushed = _Result(batch, i)
            pushed.palm_pose = pushed.palm_pose @ _translation(0.0, 0.0, 3.0)
            assert _deepest_crossing(hand, tris, pushed) > 0.5
    # every status counted: what the meshes gave, in one table (printed with -s)
    print({k: dict(zip(STATUS_NAMES, v.tolist())) for k, v in counts.items()})


class _Result:
    """Row i of a batch, as _deepest_crossing reads a result."""

    def __init__(self, batch, i: int) -> None:
        self.joints, self.palm_pose = batch.joints[i], batch.palm_pose[i]


def test_urdf_sdf_and_scenes_are_read_with_their_transforms(tmp_path) -> None:
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    box.export(tmp_path / "part.obj")
    (tmp_path / "obj.urdf").write_text(
        '<robot name="o"><link name="base"><collision><origin xyz="0.5 0 0" rpy="0 0 1.5707963267948966"/>'
        '<geometry><mesh filename="package://pkg/part.obj" scale="2 2 2"/></geometry></collision></link>'
        '<link name="lid"><collision><geometry><box size="0.1 0.1 0.01"/></geometry></collision></link>'
        '<joint name="j" type="fixed"><parent link="base"/><child link="lid"/><origin xyz="0 0 1"/></joint></robot>')
    obj = load_mesh(tmp_path / "obj.urdf")  # URDF: metres by default
    v = obj.mesh().vertices
    part = v[:8]
    np.testing.assert_allclose(np.sort(np.ptp(part, axis=0)), [200.0, 400.0, 600.0], atol=1e-9)
    np.testing.assert_allclose(part.mean(axis=0), [500.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.ptp(part, axis=0)[:2], [400.0, 200.0], atol=1e-9)  # turned 90 degrees about z
    np.testing.assert_allclose(v[8:].mean(axis=0), [0.0, 0.0, 1000.0], atol=1e-9)
    assert "URDF collision geometry: 2 geometries" in obj.notes[0]
    (tmp_path / "obj.sdf").write_text(
        '<sdf version="1.6"><model name="o"><link name="l"><pose>0 0 0.25 0 0 0</pose><collision name="c">'
        '<pose>0.1 0 0 0 0 0</pose><geometry><mesh><uri>part.obj</uri><scale>1 1 1</scale></mesh></geometry>'
        '</collision></link></model></sdf>')
    np.testing.assert_allclose(load_mesh(tmp_path / "obj.sdf").mesh().vertices.mean(axis=0), [100.0, 0.0, 250.0], atol=1e-9)
    scene = trimesh.Scene([box, trimesh.creation.box(extents=(0.05, 0.05, 0.05), transform=_translation(1, 0, 0))])
    scene.export(tmp_path / "scene.glb")
    s = load_mesh(tmp_path / "scene.glb", units="m")
    assert len(s.mesh().faces) == 24 and "a scene of 2 meshes, concatenated" in s.notes[0]


def test_repair_closes_small_holes_and_says_so(tmp_path) -> None:
    cube = trimesh.creation.box(extents=(50, 50, 50))
    holed = trimesh.Trimesh(cube.vertices, cube.faces[1:], process=False)
    assert not load_mesh(holed).is_closed
    with pytest.warns(UserWarning, match="changed the mesh: .* watertight False -> True"):
        fixed = load_mesh(holed, repair=True)
    assert fixed.is_closed and fixed.center_source == "volume" and "repair" in fixed.notes[-1]
    np.testing.assert_allclose(fixed.center_of_mass(), [0.0, 0.0, 0.0], atol=1e-9)


@pytest.mark.parametrize("bad, exc, match", [
    ((np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), ValueError, "cannot be a surface: no faces"),
    ((np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), [[0, 1, 2]]), ValueError, "vertices must be finite"),
    ((np.array([[0, 0, 0], [1, 0, 0], [np.inf, 1, 0]]), [[0, 1, 2]]), ValueError, "vertices must be finite"),
    ((np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]]), [[0, 1, 2], [0, 2, 1]]), ValueError, "all 2 faces are degenerate"),
    ((np.eye(3), [[0, 1, 5]]), ValueError, "faces index vertices out of range"),
    ("not a mesh", FileNotFoundError, "does not exist"),
    (12, TypeError, "must be a Mesh"),
])
def test_bad_meshes_are_refused_with_a_reason(bad, exc, match) -> None:
    with pytest.raises(exc, match=match):
        load_mesh(bad)


def test_bad_files_and_units(tmp_path) -> None:
    with pytest.raises(ValueError, match="units = 'inches' is not a length unit"):
        load_mesh(trimesh.creation.box(), units="inches")
    with pytest.raises(ValueError, match="scale = -1.0 is out of range"):
        load_mesh(trimesh.creation.box(), scale=-1.0)
    junk = tmp_path / "junk.obj"
    junk.write_bytes(b"\x00\x01 this is not a mesh")
    with pytest.raises(ValueError, match="junk.obj"):
        load_mesh(junk)
    (tmp_path / "bad.urdf").write_text("<robot><link name='a'>")
    with pytest.raises(ValueError, match="is not valid XML"):
        load_mesh(tmp_path / "bad.urdf")
    with pytest.raises(ValueError, match="is not a file"):
        load_mesh(tmp_path)
    pts = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((50, 3))).export(pts)
    with pytest.raises(ValueError, match="is a point cloud, not a mesh: read it with sqgrasp.load_points"):
        load_mesh(pts)
    with pytest.raises(FileNotFoundError):
        load_points(tmp_path / "missing.pcd")
    with pytest.raises(ValueError, match="unsupported extension"):
        load_points(junk)
    with pytest.raises(ValueError, match="units = 'yd'"):
        load_points(pts, units="yd")


# ----------------------------------------------------------------------------------------------------
# Point clouds

def _sphere_cloud(n: int = 400, radius: float = 0.05):
    rng = np.random.default_rng(3)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return radius * d, d


def _write_pcd(path, pts, normals, binary: bool) -> None:
    cols = np.hstack([pts, normals]).astype(np.float32)
    head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z normal_x normal_y normal_z\nSIZE 4 4 4 4 4 4\nTYPE F F F F F F\n"
            f"COUNT 1 1 1 1 1 1\nWIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(pts)}\n")
    with open(path, "wb") as fh:
        if binary:
            fh.write((head + "DATA binary\n").encode())
            fh.write(cols.tobytes())
        else:
            fh.write((head + "DATA ascii\n").encode())
            np.savetxt(fh, cols)


def test_point_clouds_in_every_format(tmp_path) -> None:
    pts, nrm = _sphere_cloud()
    np.save(tmp_path / "c.npy", np.hstack([pts, nrm]))
    np.savetxt(tmp_path / "c.xyz", np.hstack([pts, nrm]))
    np.savetxt(tmp_path / "c3.txt", pts)
    _write_pcd(tmp_path / "a.pcd", pts, nrm, binary=False)
    _write_pcd(tmp_path / "b.pcd", pts, nrm, binary=True)
    trimesh.PointCloud(pts).export(tmp_path / "c.ply")
    for name, tol in (("c.npy", 1e-12), ("c.xyz", 1e-12), ("a.pcd", 1e-4), ("b.pcd", 1e-4)):
        cloud = load_points(tmp_path / name, units="m")
        np.testing.assert_allclose(cloud.points, pts * 1000, atol=tol * 1000, err_msg=name)
        np.testing.assert_allclose(cloud.normals, nrm, atol=tol * 10, err_msg=name)
    assert load_points(tmp_path / "c3.txt").normals is None
    ply = load_points(tmp_path / "c.ply", units="cm")
    np.testing.assert_allclose(ply.points, pts * 10, atol=1e-9)


def test_estimated_normals_and_reconstruction() -> None:
    pytest.importorskip("point_cloud_utils", reason="normal estimation needs point-cloud-utils: pip install 'sqgrasp[points]'")
    pts, nrm = _sphere_cloud(2000, 50.0)
    cloud = sqgrasp.PointCloud(pts).with_normals(16)
    cos = np.einsum("ij,ij->i", cloud.normals, nrm)
    assert np.median(cos) > 0.999 and cos.min() > 0.9  # outward, within a few degrees of the true normal
    obj = sqgrasp.PointCloud(pts).reconstruct("convex_hull")
    assert obj.is_closed and obj.repairs.flipped_faces >= 0
    np.testing.assert_allclose(obj.center_of_mass(), [0, 0, 0], atol=1.0)
    with pytest.raises(ValueError, match="method = 'magic' is not a reconstruction"):
        sqgrasp.PointCloud(pts).reconstruct("magic")


def test_the_test_command_on_a_mesh_file(tmp_path, capsys) -> None:
    from sqgrasp.cli import main

    sq = Superquadric(1.0, 0.3)
    mesh = sq.mesh(16)
    path = tmp_path / "part.stl"
    sqgrasp.Mesh(mesh.vertices / 1000.0, mesh.faces).save(path)  # an STL in metres: a triangle soup
    out = tmp_path / "grasps.csv"
    assert main(["test", str(path), "--units", "m", "--grasps", "30", "--out", str(out), "--json"]) == 0
    import json

    info = json.loads(capsys.readouterr().out)
    assert info["closed"] and info["center_source"] == "volume" and sum(info["status"].values()) == 30
    np.testing.assert_allclose(info["extent_mm"], mesh.extents, rtol=1e-6)
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (30, 10) and info["best"][0]["quality"] == pytest.approx(table[:, 9].max(), abs=1e-6)
    assert main(["test", str(path), "--grasps", "5"]) == 0  # metres read as mm: it runs, and warns
    assert "pass units='m' (-> 180 mm)" in capsys.readouterr().err
    assert main(["test", str(tmp_path / "missing.obj")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["test", str(path), "--grasps", "0"]) == 2
    assert "--grasps 0 is out of range" in capsys.readouterr().err
