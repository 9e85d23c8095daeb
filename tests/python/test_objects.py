"""The object abstraction (sqgrasp.objects): posed and axes-form superquadrics in the world frame, the
ObjectSpec round trips, mesh objects against superquadric objects in the tester, bad input."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.features import FEATURE_LAYOUT, grasp_features, object_features
from sqgrasp.objects import GraspObject, MeshObject, ObjectSpec, families
from sqgrasp.sampling import (
    ChunkSpec,
    SamplingProtocol,
    paper_positions,
    paper_protocol,
)

SHAPES = [(0.3, 0.3), (1.0, 0.3), (1.0, 1.0), (1.7, 1.7), (0.3, 1.7), (2.0, 2.0), (0.1, 0.5)]


def _pose(angle: float = 0.7, axis: tuple[float, float, float] = (1.0, -2.0, 0.5),
          t: tuple[float, float, float] = (120.0, -35.0, 410.0)) -> np.ndarray:
    k = np.asarray(axis) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    r = np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = r, t
    return m


ETA = np.linspace(-math.pi / 2, math.pi / 2, 13)[:, None]
OMEGA = np.linspace(-math.pi, math.pi, 17)[None, :]


@pytest.mark.parametrize("e1,e2", SHAPES)
def test_posed_points_are_the_unposed_ones_moved(e1: float, e2: float) -> None:
    pose = _pose()
    r, t = pose[:3, :3], pose[:3, 3]
    flat = Superquadric(e1, e2, a=(1.0, 0.7, 1.3))
    posed = Superquadric(e1, e2, a=(1.0, 0.7, 1.3), pose=pose)
    p0, p1 = flat.surface_point(ETA, OMEGA), posed.surface_point(ETA, OMEGA)
    np.testing.assert_allclose(p1, p0 @ r.T + t, rtol=0, atol=1e-12 * 500)
    np.testing.assert_allclose(posed.normal(ETA, OMEGA), flat.normal(ETA, OMEGA) @ r.T, rtol=0, atol=1e-12)
    # world-frame inside-outside: 1 on the world surface, < 1 at the world centre, > 1 outside
    np.testing.assert_allclose(posed.inside_outside(p1), 1.0, atol=1e-9)
    assert posed.inside_outside(t) == 0.0
    assert np.all(posed.inside_outside(p1 + 5.0 * posed.normal(ETA, OMEGA)) > 1.0)
    np.testing.assert_allclose(posed.inside_outside(p1), flat.inside_outside(p0), atol=1e-9)
    # the mesh is the same mesh moved, still closed and outward; ray points and angles invert in world frame
    m0, m1 = flat.mesh(25), posed.mesh(25)
    np.testing.assert_allclose(m1.vertices, m0.vertices @ r.T + t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(m1.faces, m0.faces)
    assert m1.is_closed and m1.volume == pytest.approx(m0.volume, rel=1e-12)
    u = p0.reshape(-1, 3)[1:-1] + 0.0  # skip the exact poles (angles are fine there too, omega undefined)
    np.testing.assert_allclose(posed.ray_point(u @ r.T), flat.ray_point(u) @ r.T + t, atol=1e-9)
    eta, omega = posed.angles(p1[3:10, 2:9])
    np.testing.assert_allclose(posed.surface_point(eta, omega), p1[3:10, 2:9], atol=1e-9)


@pytest.mark.parametrize("e1,e2", SHAPES)
def test_axes_form_equals_extent_form_bit_for_bit(e1: float, e2: float) -> None:
    for a, extent in [((1.0, 1.0, 1.0), 180.0), ((1.0, 2.0, 0.5), 180.0), ((3.0, 1.0, 1.5), 120.0)]:
        ext = Superquadric(e1, e2, a=a, extent=extent)
        ax = Superquadric(e1, e2, axes=ext.semi_axes)
        np.testing.assert_array_equal(ax.semi_axes, ext.semi_axes)
        assert ax.extent == ext.extent
        np.testing.assert_array_equal(ax.surface_point(ETA, OMEGA), ext.surface_point(ETA, OMEGA))
        np.testing.assert_array_equal(ax.normal(ETA, OMEGA), ext.normal(ETA, OMEGA))
        np.testing.assert_array_equal(ax.mesh(25).vertices, ext.mesh(25).vertices)
        pts = ext.surface_point(ETA, OMEGA) * 1.1
        np.testing.assert_array_equal(ax.inside_outside(pts), ext.inside_outside(pts))
    # the paper's default form is 90 mm semi-axes, and an explicit identity pose is no pose at all
    paper = Superquadric(1.0, 0.3)
    for other in (Superquadric(1.0, 0.3, axes=(90.0, 90.0, 90.0)), Superquadric(1.0, 0.3, pose=np.eye(4))):
        np.testing.assert_array_equal(other.mesh(25).vertices, paper.mesh(25).vertices)
    assert Superquadric(1.0, 0.3, pose=np.eye(4)).spec == paper.spec


def test_paper_superquadric_mesh_unchanged_by_the_pose_machinery() -> None:
    """The extent form, posed by the identity, goes through no transform (not even 0 + x)."""
    m = Superquadric(1.7, 0.3).mesh(25)
    assert m.vertices.shape == (554, 3) and m.faces.shape == (1104, 3)
    assert Superquadric(1.7, 0.3).posed is False
    np.testing.assert_array_equal(Superquadric(1.7, 0.3).pose, np.eye(4))


def test_object_spec_hash_equality_pickle_and_json() -> None:
    specs = [Superquadric(1.0, 0.3).spec, Superquadric(0.5, 1.5, a=(1, 2, 3), extent=150).spec,
             Superquadric(1.0, 0.3, axes=(40.0, 50.0, 60.0), pose=_pose()).spec]
    for spec in specs:
        same = ObjectSpec(spec.kind, tuple(spec.params), spec.pose)
        assert same == spec and hash(same) == hash(spec)
        assert pickle.loads(pickle.dumps(spec)) == spec
        assert ObjectSpec.from_json(spec.to_json()) == spec
        assert spec.build().spec == spec
        obj = spec.build()
        back = pickle.loads(pickle.dumps(obj))  # objects pickle as their spec
        assert isinstance(back, Superquadric) and back == obj
        np.testing.assert_array_equal(back.mesh(12).vertices, obj.mesh(12).vertices)
    assert len(set(specs)) == 3
    assert specs[0] != ObjectSpec("superquadric", (("e1", 1.0), ("e2", 0.31), ("a", (1.0, 1.0, 1.0)), ("extent", 180.0)))
    assert {"superquadric", "mesh"} <= set(families())
    # pose normalised: 16 floats; lists/arrays in params become tuples (hashable)
    s = ObjectSpec("superquadric", {"e1": 1.0, "e2": 1.0, "axes": np.array([1.0, 2.0, 3.0])}, _pose().ravel().tolist())
    assert s.param("axes") == (1.0, 2.0, 3.0) and len(s.pose) == 16 and isinstance(hash(s), int)


def test_mesh_object_spec_round_trip() -> None:
    m = Superquadric(1.0, 0.3).mesh(10)
    obj = MeshObject(m, pose=_pose(), center=(1.0, 2.0, 3.0))
    spec = obj.spec
    assert pickle.loads(pickle.dumps(spec)) == spec and hash(spec) == hash(ObjectSpec.from_json(spec.to_json()))
    back = spec.build()
    np.testing.assert_array_equal(back.mesh().vertices, obj.mesh().vertices)
    np.testing.assert_allclose(obj.center_of_mass(), _pose()[:3, :3] @ [1.0, 2.0, 3.0] + _pose()[:3, 3])


def test_stream_keys_of_paper_chunks_are_unchanged() -> None:
    proto = paper_protocol()
    c = proto.chunks()[5]
    assert c.key == f"paper|e1={c.e1!r}|e2={c.e2!r}|eta={c.eta!r}|omega={c.omega!r}"
    assert c.id == "paper-s00-p005" and c.extent == 180.0
    assert c.object == Superquadric(c.e1, c.e2).spec
    # a protocol given the same shape as a spec is the same protocol (pairs kept as pairs)
    same = paper_protocol(shapes=[Superquadric(0.3, 0.3).spec, (0.3, 1.0)])
    assert same.shapes == ((0.3, 0.3), (0.3, 1.0))
    # a posed superquadric gets its own key and stream
    posed = SamplingProtocol("t", [Superquadric(1.0, 1.0, pose=_pose())], paper_positions(), 3)
    ck = posed.chunks()[0]
    assert ck.key.startswith("t|object=") and "pose" in ck.key
    g = posed.sample()
    flat = SamplingProtocol("t", [(1.0, 1.0)], paper_positions(), 3).sample()
    r, t = _pose()[:3, :3], _pose()[:3, 3]
    np.testing.assert_allclose(g.points, flat.points @ r.T + t, atol=1e-9)
    np.testing.assert_allclose(g.normals, flat.normals @ r.T, atol=1e-12)


def test_features_dispatch_by_family() -> None:
    sq = Superquadric(1.0, 0.3)
    assert sq.feature_layout == FEATURE_LAYOUT == "sqgrasp.table1.v1"
    eta, omega = np.array([0.2, 0.9, 1.3]), np.array([0.1, -2.0, 3.0])
    rolls, spreads = np.array([0.1, 2.0, 5.0]), np.array([0.0, 0.4, 1.5])
    pts = sq.surface_point(eta, omega)
    np.testing.assert_array_equal(object_features(sq, pts, rolls, spreads), grasp_features(1.0, 0.3, pts, rolls, spreads))
    posed = Superquadric(1.0, 0.3, pose=_pose())  # features do not move with the pose
    np.testing.assert_allclose(object_features(posed, posed.surface_point(eta, omega), rolls, spreads),
                               grasp_features(1.0, 0.3, pts, rolls, spreads), atol=1e-12)
    with pytest.raises(ValueError, match="feature_layout = None"):
        object_features(Superquadric(1.0, 0.3, a=(1, 2, 1)), pts, rolls, spreads)
    with pytest.raises(ValueError, match="feature_layout = None"):
        object_features(MeshObject(sq.mesh(8)), pts, rolls, spreads)


def test_mesh_object_and_superquadric_give_the_same_tester_results() -> None:
    hand = sqgrasp.barrett_hand()
    sq = Superquadric(1.0, 0.3, pose=_pose(0.4, (0.0, 1.0, 1.0), (10.0, 20.0, -30.0)))
    by_sq = sqgrasp.GraspTester.for_object(hand, sq, 25, compute_volume=True)
    # "surface" is GraspIt!'s centre, the superquadric family's; a closed MeshObject defaults to its volume's
    by_mesh = sqgrasp.GraspTester.for_object(hand, MeshObject(sq.mesh(25), center="surface"), compute_volume=True)
    plain = sqgrasp.GraspTester(hand, sq.mesh(25), compute_volume=True)
    eta = np.repeat([0.0, 0.6, 1.2, math.pi / 2], 6)
    omega = np.tile([0.0, 0.5, 1.0, 1.5, 2.5, -2.0], 4)
    p, n = sq.surface_point(eta, omega), sq.normal(eta, omega)
    rolls, spreads = np.linspace(0.0, 6.0, 24), np.linspace(0.0, 1.5, 24)
    outs = [t.test_many(p, n, rolls, spreads, threads=1) for t in (by_sq, by_mesh, plain)]
    for t in (by_mesh, plain):
        np.testing.assert_array_equal(t.object_center, by_sq.object_center)
        assert t.object_max_radius == by_sq.object_max_radius
    for o in outs[1:]:
        for name in ("status", "quality", "volume", "num_contacts", "link_mask", "dofs", "palm_pose"):
            np.testing.assert_array_equal(getattr(o, name), getattr(outs[0], name), err_msg=name)
    assert np.count_nonzero(outs[0].quality > 0) > 5
    # a given centre and R reach the quality (torques about another point, another scale)
    other = sqgrasp.GraspTester.for_object(hand, MeshObject(sq.mesh(25), center=sq.pose[:3, 3], torque_scale=150.0))
    np.testing.assert_array_equal(other.object_center, sq.pose[:3, 3])
    assert other.object_max_radius == 150.0


def test_generation_worker_builds_the_tester_from_the_spec() -> None:
    from sqgrasp.generation import run_chunk
    from sqgrasp.generation.config import tester_config
    from sqgrasp.generation.worker import clear_caches, tester_for

    clear_caches()
    cfg = tester_config(resolution=12)
    proto = SamplingProtocol("t", [(1.0, 1.0), Superquadric(1.0, 1.0, pose=_pose())], [[0.3, 0.4]], 4)
    flat, posed = proto.chunks()
    t = tester_for(posed, cfg)
    assert isinstance(t.object, GraspObject) and t.object.spec == posed.object and tester_for(posed, cfg) is t
    a, b = run_chunk(flat, cfg), run_chunk(posed, cfg)
    assert a.num_rows == b.num_rows == 4


@pytest.mark.parametrize("call,match", [
    (lambda: Superquadric(1.0, 1.0, pose=np.diag([2.0, 1.0, 1.0, 1.0])), r"pose is not rigid.*R\^T R - I"),
    (lambda: Superquadric(1.0, 1.0, pose=np.diag([-1.0, 1.0, 1.0, 1.0])), r"pose is a reflection: det R = -1"),
    (lambda: Superquadric(1.0, 1.0, pose=np.ones((3, 4))), r"pose must be a 4x4"),
    (lambda: Superquadric(1.0, 1.0, pose=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]), r"pose has last row"),
    (lambda: Superquadric(1.0, 1.0, axes=(10.0, -1.0, 5.0)), r"axes\[1\] = -1.0 is out of range: allowed 0 < axes\[1\]"),
    (lambda: Superquadric(1.0, 1.0, axes=(10.0, 0.0, 5.0)), r"axes\[1\] = 0.0 is out of range"),
    (lambda: Superquadric(1.0, 1.0, a=(1, 1, 1), axes=(10.0, 10.0, 5.0)), r"either axes= .* or a= and extent="),
    (lambda: Superquadric(1.0, 1.0, axes=(10.0, 10.0)), r"axes must have shape \(3,\)"),
    (lambda: ObjectSpec("cube", ()), r"kind = 'cube' is not an object family: allowed composite, mesh, superquadric"),
    (lambda: ObjectSpec("superquadric", (("e1", 1.0), ("e2", 1.0)), [1.0] * 16), r"pose"),
    (lambda: ObjectSpec("superquadric", (("e1", 1.0), ("e2", 1.0), ("b", 2.0))).build(), r"takes params e1, e2"),
    (lambda: ObjectSpec("superquadric", (("e1", 3.0), ("e2", 1.0))).build(), r"e1 = 3.0 is out of range"),
    (lambda: MeshObject(Superquadric(1.0, 1.0).mesh(8), units="inch"), r"units = 'inch' is not a length unit: allowed 'mm', 'cm', 'm'"),
    (lambda: MeshObject(Superquadric(1.0, 1.0).mesh(8), torque_scale=-2.0), r"torque_scale = -2.0 is out of range"),
    (lambda: SamplingProtocol("t", [MeshObject(Superquadric(1.0, 1.0).mesh(8))], [[0.0, 0.0]], 1),
     r"shapes\[0\] is a 'mesh' object: .* surface parameters"),
])
def test_bad_input_names_parameter_value_and_allowed(call, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises((ValueError, TypeError), match=match):
        call()


def test_for_object_refuses_other_things() -> None:
    hand = sqgrasp.barrett_hand()
    with pytest.raises(TypeError, match="obj must be a sqgrasp.objects.GraspObject"):
        sqgrasp.GraspTester.for_object(hand, Superquadric(1.0, 1.0).mesh(8))
    with pytest.raises(TypeError, match="unknown options"):
        sqgrasp.GraspTester.for_object(hand, Superquadric(1.0, 1.0), 8, colour="red")
    with pytest.raises(TypeError, match="'mesh' object: it has no e1"):
        _ = ChunkSpec("t", 0, 0, 0, MeshObject(Superquadric(1.0, 1.0).mesh(8)).spec, 0.0, 0.0, 1, (0.0, 1.0),
                      (0.0, 1.0), 0).e1


def test_a_posed_object_protocol_round_trips_through_the_manifest(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from sqgrasp.dataset import protocol_from_manifest, read_manifest

    posed = Superquadric(1.0, 0.3, axes=(60.0, 80.0, 90.0), pose=_pose())
    proto = SamplingProtocol("t", [(1.0, 1.0), posed], [[0.3, 0.4], [1.0, 0.2]], 2)
    out = tmp_path / "d"
    sqgrasp.generate(proto, out, workers=0, resolution=10, progress=False)
    manifest = read_manifest(out)
    shapes = manifest["config"]["protocol"]["shapes"]
    assert shapes[0] == [1.0, 1.0] and shapes[1]["kind"] == "superquadric" and len(shapes[1]["pose"]) == 16
    back = protocol_from_manifest(manifest)
    assert back.objects == proto.objects and [c.key for c in back.chunks()] == [c.key for c in proto.chunks()]
    again = sqgrasp.generate(proto, out, workers=0, resolution=10, progress=False)  # resumes: nothing to do
    assert again.n_grasps == 8
    table = sqgrasp.load_dataset(out)
    assert table.num_rows == 8
