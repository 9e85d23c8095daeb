"""GraspTester from Python: batch = loop, threads agree, contacts lie within the threshold of their
links (checked with an independent numpy distance), no hand edge crosses the object surface."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import sqgrasp
from sqgrasp import Superquadric
from reference_geometry import point_triangle_distance, segments_cross_triangles


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


@pytest.fixture(scope="module")
def sphere_tester(hand):
    return sqgrasp.GraspTester(hand, Superquadric(1.0, 1.0).mesh(), object_material="metal")


def random_grasps(sq: Superquadric, n: int, seed: int):
    rng = np.random.default_rng(seed)
    eta = rng.uniform(-1.5, 1.5, n)
    omega = rng.uniform(-np.pi, np.pi, n)
    return sq.surface_point(eta, omega), sq.normal(eta, omega), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, np.pi / 2, n)


def test_sphere_equator(sphere_tester) -> None:
    r = sphere_tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, np.deg2rad(60))
    assert r.ok
    assert "palm" in r.links_in_contact
    assert r.num_contacts >= 4
    assert 0.0 < r.min_gap < 0.2


def world_link_triangles(hand, result) -> list[np.ndarray]:
    poses = hand.link_poses_from_joints(result.joints, result.palm_pose)
    tris = []
    for mesh, pose in zip(hand.link_meshes(), poses):
        v = mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
        tris.append(v[mesh.faces])
    return tris


@pytest.mark.parametrize("shape", [(1.0, 1.0), (0.3, 0.3), (1.7, 0.3)])
def test_contacts_within_threshold_and_no_crossing(hand, shape) -> None:
    sq = Superquadric(*shape)
    mesh = sq.mesh()
    tester = sqgrasp.GraspTester(hand, mesh)
    obj_tris = mesh.vertices[mesh.faces]
    pts, nrm, roll, spread = random_grasps(sq, 12, seed=3)
    for i in range(len(pts)):
        r = tester.test(pts[i], nrm[i], roll[i], spread[i])
        if not r.ok:
            continue
        link_tris = world_link_triangles(hand, r)
        for p, b in zip(r.contact_positions, r.contact_links):
            d_link = point_triangle_distance(p[None], link_tris[b])[0]
            d_obj = point_triangle_distance(p[None], obj_tris)[0]
            assert d_link < 0.2 + 1e-9
            assert d_obj < 1e-6
        for tri in link_tris:
            edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
            assert not segments_cross_triangles(edges[:, 0], edges[:, 1], obj_tris)


def test_batch_equals_loop_and_threads(hand) -> None:
    sq = Superquadric(1.0, 0.3)
    tester = sqgrasp.GraspTester(hand, sq.mesh())
    pts, nrm, roll, spread = random_grasps(sq, 24, seed=5)
    b1 = tester.test_many(pts, nrm, roll, spread, threads=1)
    b2 = tester.test_many(pts, nrm, roll, spread, threads=2, contacts=True)
    for name in ("status", "quality", "num_contacts", "link_mask", "dofs", "joints", "palm_pose"):
        np.testing.assert_array_equal(getattr(b1, name), getattr(b2, name), err_msg=name)
    for i in range(len(pts)):
        r = tester.test(pts[i], nrm[i], roll[i], spread[i])
        assert r.quality == b1.quality[i]
        np.testing.assert_array_equal(r.joints, b1.joints[i])
        assert r.num_contacts == b1.num_contacts[i]
        np.testing.assert_array_equal(r.contact_positions, b2.contacts["position"][b2.contacts["grasp"] == i])


def test_python_threads_agree(hand) -> None:
    sq = Superquadric(1.7, 1.0)
    tester = sqgrasp.GraspTester(hand, sq.mesh())
    pts, nrm, roll, spread = random_grasps(sq, 16, seed=9)
    ref = tester.test_many(pts, nrm, roll, spread, threads=1)
    out: list = [None] * 4

    def work(k: int) -> None:
        out[k] = tester.test_many(pts, nrm, roll, spread, threads=1)

    ts = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o.joints, ref.joints)
        np.testing.assert_array_equal(o.quality, ref.quality)


def test_no_contact_when_missing(sphere_tester) -> None:
    pose = np.eye(4)
    pose[:3, 3] = [0.0, 300.0, -400.0]  # approach along +z, passing beside the sphere
    r = sphere_tester.test_pose(pose, 0.0)
    assert r.status == "no_contact"


def test_bad_input(hand, sphere_tester) -> None:
    with pytest.raises(ValueError, match="normal must be a unit vector"):
        sphere_tester.test([90, 0, 0], [2, 0, 0], 0.0, 0.0)
    with pytest.raises(ValueError, match="point must be finite"):
        sphere_tester.test([np.nan, 0, 0], [1, 0, 0], 0.0, 0.0)
    with pytest.raises(ValueError, match="normals must have shape"):
        sphere_tester.test_many(np.zeros((3, 3)), np.zeros((2, 3)), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="object_material"):
        sqgrasp.GraspTester(hand, Superquadric(1.0, 1.0).mesh(), object_material="cheese")
    v, f = Superquadric(1.0, 1.0).mesh(8).vertices, Superquadric(1.0, 1.0).mesh(8).faces
    with pytest.raises(ValueError, match="cannot be a surface: all 1 faces are degenerate"):
        sqgrasp.GraspTester(hand, (v, np.array([[0, 0, 1]])))  # its one face repeats a vertex
    with pytest.raises(ValueError, match="units = 'ft' is not a length unit"):
        sqgrasp.GraspTester(hand, (v, f), units="ft")
    with pytest.raises(TypeError, match="hand must be"):
        sqgrasp.GraspTester("barrett", Superquadric(1.0, 1.0).mesh())
    with pytest.raises(ValueError, match="palm_pose"):
        sphere_tester.test_pose(np.ones((4, 4)), 0.0)
    assert sphere_tester.test_many(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0)).status.shape == (0,)


def _box(size: float):
    import trimesh

    b = trimesh.creation.box(extents=(size, size, size))
    return np.asarray(b.vertices), np.asarray(b.faces)


def test_a_box_far_smaller_than_the_hand_is_no_grasp(hand) -> None:
    # A 0.1 m box read as mm (0.1 mm): the palm touches and the fingers close on air. That is no grasp,
    # and the status must say so instead of 'ok' with quality 0. Building the tester warns, naming the fix.
    with pytest.warns(UserWarning, match=r"largest extent is 0.1 mm, outside the 10-1000 mm .* units='m' \(-> 100 mm\)"):
        tester = sqgrasp.GraspTester(hand, _box(0.1), object_material="metal")
    normals = np.repeat([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], 4, axis=0)
    points = 0.05 * normals
    rolls = np.tile(np.linspace(0, 1.5, 4), 3)
    batch = tester.test_many(points, normals, rolls, np.full(12, np.radians(60)))
    assert set(batch.status_names) == {"no_finger_contact"}
    assert np.all(batch.quality == 0.0)
    one = tester.test(points[0], normals[0], 0.0, np.radians(60))
    assert one.status == "no_finger_contact" and not one.ok and one.links_in_contact == ("palm",)
    # The same box in mm (100 mm) is grasped: fingers touch and the status is ok.
    big = sqgrasp.GraspTester(hand, _box(100.0), object_material="metal")
    r = big.test([50.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.0, np.radians(60))
    assert r.ok and any(name != "palm" for name in r.links_in_contact)


def test_batch_links_in_contact_decode_the_bitmask_as_single_tests_do(sphere_tester) -> None:
    sq = Superquadric(1.0, 1.0)
    p, n, r, s = random_grasps(sq, 12, seed=4)
    batch = sphere_tester.test_many(p, n, r, s, threads=1)
    for i in range(len(batch)):
        assert batch.links_in_contact(i) == sphere_tester.test(p[i], n[i], r[i], s[i]).links_in_contact
    assert any(len(batch.links_in_contact(i)) >= 2 for i in range(len(batch)))
    with pytest.raises(ValueError, match="i = 12"):
        batch.links_in_contact(12)


def test_the_tester_says_which_distances_it_uses(hand) -> None:
    mesh = Superquadric(1.0, 1.0).mesh(13)
    assert sqgrasp.GraspTester(hand, mesh).distance_backend == "exact_parts"
    assert sqgrasp.GraspTester(hand, mesh, reference_distances=True).distance_backend == "fcl_reference"


def test_testers_with_different_options_share_one_objects_trees(hand) -> None:
    from sqgrasp.shapes import Superquadric

    sq = Superquadric(1.0, 0.3)
    exact = sqgrasp.GraspTester.for_object(hand, sq)
    reference = sqgrasp.GraspTester.for_object(hand, sq, reference_distances=True, compute_volume=False)
    assert exact._core.object is reference._core.object  # built once: the trees are shared
    assert sqgrasp.GraspTester.for_object(hand, sq, object_material="rubber")._core.object is not exact._core.object
    mesh = sq.mesh()
    assert sqgrasp.GraspTester(hand, mesh)._core.object is sqgrasp.GraspTester(hand, mesh, max_backoff=10.0)._core.object
    # sharing changes nothing: a tester on a fresh object gives the same bits
    fresh = sqgrasp.GraspTester.for_object(hand, Superquadric(1.0, 0.3))
    assert fresh._core.object is not exact._core.object
    p, n = sq.surface_point([0.1, 0.5, -0.7], [0.3, 2.0, -1.0]), sq.normal([0.1, 0.5, -0.7], [0.3, 2.0, -1.0])
    a, b = exact.test_many(p, n, np.zeros(3), np.ones(3)), fresh.test_many(p, n, np.zeros(3), np.ones(3))
    np.testing.assert_array_equal(a.quality, b.quality)
    np.testing.assert_array_equal(a.dofs, b.dofs)
