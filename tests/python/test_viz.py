"""Grasp pictures and scene files (sqgrasp.viz): real occlusion against a brute-force ray caster, far-side
contacts hidden, batch rows rendered without re-testing, and GLB scenes read back with trimesh."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sqgrasp
from sqgrasp import Superquadric
from sqgrasp.viz import (
    OBJECT_ID,
    GraspView,
    export_scene,
    grasp_image,
    grasp_view,
    render_grasp,
)


def _tester(e1: float, e2: float) -> sqgrasp.GraspTester:
    return sqgrasp.GraspTester(sqgrasp.barrett_hand(), Superquadric(e1, e2).mesh())


@pytest.fixture(scope="module")
def sphere_grasp():
    """A force-closure grasp on the sphere with the palm at +x."""
    tester = _tester(1.0, 1.0)
    r = tester.test([90.0, 0.0, 0.0], [1.0, 0.0, 0.0], 0.3, np.deg2rad(60))
    assert r.status == "ok" and r.num_contacts >= 3
    return r


@pytest.fixture(scope="module")
def box_batch():
    """Three grasps on the rounded box (0.3, 0.3) tested in one batch, with contacts."""
    sq = Superquadric(0.3, 0.3)
    tester = sqgrasp.GraspTester(sqgrasp.barrett_hand(), sq.mesh())
    etas, omegas = np.array([0.2, 0.5, 0.0]), np.array([0.3, 0.1, 0.7])
    pts = np.array([sq.surface_point(e, o) for e, o in zip(etas, omegas)])
    nrm = np.array([sq.normal(e, o) for e, o in zip(etas, omegas)])
    rolls, spreads = np.array([0.3, 1.2, 2.0]), np.radians([60.0, 20.0, 80.0])
    batch = tester.test_many(pts, nrm, rolls, spreads, threads=1, contacts=True)
    return tester, batch, (pts, nrm, rolls, spreads)


def _ray_cast_bodies(view: GraspView, image, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The body nearest the camera along each pixel-centre ray, by Moller-Trumbore against every triangle."""
    meshes = [view.mesh] + view.link_meshes()
    tris = np.concatenate([m.vertices[m.faces] for m in meshes])
    ids = np.concatenate([np.full(len(m.faces), b) for b, m in enumerate(meshes)])
    d = -image.view
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    pvec = np.cross(d, e2)
    det = np.einsum("td,td->t", e1, pvec)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    out = np.full(len(rows), -1)
    for k, (r, c) in enumerate(zip(rows, cols)):
        o, _ = image.ray(r + 0.5, c + 0.5)
        o = o - 1000.0 * d  # start well in front of the scene
        s = o - tris[:, 0]
        u = np.einsum("td,td->t", s, pvec) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("td,td->t", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        if hit.any():
            out[k] = ids[np.flatnonzero(hit)[np.argmin(t[hit])]]
    return out


@pytest.mark.parametrize("shape, azim", [((0.3, 0.3), -60.0), ((0.3, 0.3), 150.0), ((1.0, 1.0), 30.0)])
def test_occlusion_matches_a_ray_caster(box_batch, sphere_grasp, shape, azim) -> None:
    tester, batch, _ = box_batch
    view = grasp_view(batch, 0, tester) if shape == (0.3, 0.3) else grasp_view(sphere_grasp)
    img = grasp_image(view, width=120, height=90, azim=azim, elev=20.0, show_contacts=False, supersample=1)
    rows, cols = np.nonzero(np.ones(img.shape, dtype=bool))
    expected = _ray_cast_bodies(view, img, rows, cols)
    got = img.body[rows, cols]
    agree = np.mean(expected == got)
    # Both body kinds are in the picture, and the z-buffer agrees with exact ray casting except on a few
    # pixels whose centre lies on a shared edge.
    assert np.count_nonzero(got == OBJECT_ID) > 500 and np.count_nonzero(got >= 1) > 300
    assert agree > 0.997, f"z-buffer and ray caster disagree on {np.count_nonzero(expected != got)} pixels"


def test_far_side_contact_is_not_drawn(sphere_grasp, tmp_path) -> None:
    import matplotlib.image as mpimg

    # Camera at -x; the hand sits at +x, behind the sphere. One marker on the near side (-90, 0, 0), one on
    # the far side (90, 0, 0), where the palm touches: both project onto the sphere's centre.
    base = grasp_view(sphere_grasp)
    near = dataclasses.replace(base, contact_positions=np.array([[-90.0, 0.0, 0.0]]), contact_links=np.array([3]))
    far = dataclasses.replace(base, contact_positions=np.array([[90.0, 0.0, 0.0]]), contact_links=np.array([0]))
    n_bodies = 1 + base.hand.num_links
    for v, visible in ((near, True), (far, False)):
        img = grasp_image(v, width=200, height=160, elev=0.0, azim=180.0)
        (col, row), = img.project(v.contact_positions)
        seen = img.body[int(row), int(col)]
        assert seen == (n_bodies if visible else OBJECT_ID)
        path = render_grasp(v, tmp_path / f"{visible}.png", width=200, height=160, elev=0.0, azim=180.0)
        px = mpimg.imread(path)[..., :3]
        red = (px[..., 0] > 0.55) & (px[..., 1] < 0.3) & (px[..., 2] < 0.3)
        if visible:
            assert red[int(row), int(col)] and red.sum() > 20
        else:
            assert red.sum() == 0  # not a single red pixel: the marker is behind the sphere
            r, _, b = px[int(row), int(col)]
            assert b > r + 0.1  # the object's blue is what is seen there


def test_real_grasp_contacts_hidden_from_behind(sphere_grasp) -> None:
    # The palm at +x touches the sphere at (90, 0, 0) and the thumb's proximal link near x = 70; the finger
    # tips wrap round to x < 0. Seen from -x the first two are behind the sphere, the tips at its rim.
    back = grasp_image(sphere_grasp, width=200, height=160, elev=0.0, azim=180.0)
    n_bodies = 1 + sphere_grasp.tester.hand.num_links
    x = sphere_grasp.contact_positions[:, 0]
    assert (x > 50.0).sum() >= 2 and (x < 0.0).sum() >= 1
    for k, (col, row) in enumerate(back.project(sphere_grasp.contact_positions)):
        if x[k] > 50.0:
            assert back.body[int(row), int(col)] == OBJECT_ID  # hidden: the sphere is drawn there
            assert not np.any(back.body == n_bodies + k)  # not a pixel of that marker anywhere
        elif x[k] < 0.0:
            assert np.count_nonzero(back.body == n_bodies + k) > 5  # a tip contact on the rim is seen


def test_batch_row_renders_like_the_single_grasp(box_batch) -> None:
    tester, batch, (pts, nrm, rolls, spreads) = box_batch
    i = 1
    single = tester.test(pts[i], nrm[i], rolls[i], spreads[i])
    v = grasp_view(batch, i, tester)
    np.testing.assert_array_equal(v.palm_pose, single.palm_pose)
    np.testing.assert_array_equal(v.joints, single.joints)
    np.testing.assert_array_equal(v.contact_positions, single.contact_positions)
    np.testing.assert_array_equal(v.contact_links, single.contact_links)
    assert v.status == single.status and v.quality == single.quality and v.contacts_known
    a = grasp_image(batch, index=i, tester=tester, width=160, height=120)
    b = grasp_image(single, width=160, height=120)
    np.testing.assert_array_equal(a.rgb, b.rgb)
    assert grasp_view(batch, -2, tester).quality == v.quality  # negative indices count from the end
    # A batch records its tester: the row renders without passing it, and another tester is refused.
    np.testing.assert_array_equal(grasp_image(batch, index=i, width=160, height=120).rgb, b.rgb)
    other = sqgrasp.GraspTester(tester.hand, tester.mesh)
    with pytest.raises(ValueError, match="not the GraspTester that produced the batch"):
        grasp_view(batch, i, other)


def test_batch_without_contacts(box_batch, tmp_path) -> None:
    tester, _, (pts, nrm, rolls, spreads) = box_batch
    batch = tester.test_many(pts, nrm, rolls, spreads, threads=1)  # contacts=False
    v = grasp_view(batch, 0, tester)
    assert not v.contacts_known and len(v.contact_positions) == 0
    img = grasp_image(batch, index=0, tester=tester, width=120, height=90)
    assert img.body.max() <= tester.hand.num_links  # no contact markers
    with pytest.raises(ValueError, match="contacts=True"):
        grasp_image(batch, index=0, tester=tester, show_contacts=True)
    assert render_grasp(batch, tmp_path / "b.png", index=2, tester=tester, width=120, height=90).stat().st_size > 500


def test_bad_input_is_named(box_batch, sphere_grasp, tmp_path) -> None:
    tester, batch, _ = box_batch
    with pytest.raises(TypeError, match="index is required"):
        grasp_view(batch)
    with pytest.raises(ValueError, match="index = 3 is out of range"):
        grasp_view(batch, 3, tester)
    import dataclasses

    with pytest.raises(TypeError, match="tester must be the GraspTester"):
        grasp_view(dataclasses.replace(batch, tester=None), 0, None)  # a batch made elsewhere, no tester
    with pytest.raises(TypeError, match="tester must be the GraspTester"):
        grasp_view(batch, 0, "tester")
    with pytest.raises(TypeError, match="index"):
        grasp_view(sphere_grasp, 0)
    with pytest.raises(TypeError, match="result must be"):
        grasp_view({"palm_pose": np.eye(4)})
    with pytest.raises(ValueError, match="width = 4"):
        grasp_image(sphere_grasp, width=4)
    with pytest.raises(ValueError, match="elev = 100"):
        grasp_image(sphere_grasp, elev=100.0)
    with pytest.raises(TypeError, match="show_contacts"):
        grasp_image(sphere_grasp, show_contacts="yes")
    with pytest.raises(ValueError, match="unsupported extension"):
        export_scene(sphere_grasp, tmp_path / "s.obj")
    with pytest.raises(ValueError, match="units = 'inch'"):
        export_scene(sphere_grasp, tmp_path / "s.glb", units="inch")


def test_png_size_with_title(sphere_grasp, tmp_path) -> None:
    import matplotlib.image as mpimg

    img = mpimg.imread(render_grasp(sphere_grasp, tmp_path / "t.png", width=300, height=200, title="a title"))
    assert img.shape[:2] == (224, 300)
    assert (img[:24, :, :3] < 0.5).any()  # the title's text
    img = mpimg.imread(render_grasp(sphere_grasp, tmp_path / "n.png", width=300, height=200))
    assert img.shape[:2] == (200, 300)


def test_glb_nodes_units_and_colours(sphere_grasp, tmp_path) -> None:
    import trimesh

    path = export_scene(sphere_grasp, tmp_path / "scene.glb")
    scene = trimesh.load(path, force="scene")
    hand = sphere_grasp.tester.hand
    k = sphere_grasp.num_contacts
    nodes = set(scene.graph.nodes_geometry)
    links = [hand.link_names[b] for b in sphere_grasp.contact_links]
    expected = {"object", *hand.link_names} | {f"contact_{j}_{links[j]}" for j in range(k)}
    assert nodes == expected and len(nodes) == 1 + hand.num_links + k
    # Metres: the object's bounds are the mesh's (mm) times 1e-3.
    obj_geom = scene.geometry[scene.graph[ "object"][1]]
    obj_world = obj_geom.bounds  # identity node transforms
    mesh = sphere_grasp.tester.mesh
    np.testing.assert_allclose(obj_world, np.array([mesh.vertices.min(0), mesh.vertices.max(0)]) * 1e-3, atol=1e-9)
    assert 0.15 < float(np.max(scene.extents)) < 0.6
    # Each contact marker sits at its contact (metres).
    for j in range(k):
        g = scene.geometry[scene.graph[f"contact_{j}_{links[j]}"][1]]
        np.testing.assert_allclose(g.vertices.mean(axis=0), sphere_grasp.contact_positions[j] * 1e-3, atol=1e-6)

    def color(node: str) -> np.ndarray:
        g = scene.geometry[scene.graph[node][1]]
        return np.asarray(g.visual.material.baseColorFactor[:3], dtype=float)

    assert color("object")[2] > color("object")[0] + 40  # blue
    assert np.all(color("finger1_distal") < 80)  # rubber: dark
    assert np.all(color("palm") > 100) and abs(color("palm")[2] - color("object")[2]) > 40  # plastic grey
    c0 = color(f"contact_0_{links[0]}")
    assert c0[0] > 180 and c0[1] < 60  # red
    names = {scene.geometry[scene.graph[n][1]].visual.material.name for n in nodes}
    assert names == nodes  # one material per body, named as its node
    # Millimetres on request.
    mm = trimesh.load(export_scene(sphere_grasp, tmp_path / "mm.glb", units="mm"), force="scene")
    np.testing.assert_allclose(mm.extents, scene.extents * 1e3, rtol=1e-6)


def test_glb_of_a_batch_row_without_contacts(box_batch, tmp_path) -> None:
    import trimesh

    tester, _, (pts, nrm, rolls, spreads) = box_batch
    batch = tester.test_many(pts, nrm, rolls, spreads, threads=1)
    scene = trimesh.load(export_scene(batch, tmp_path / "b.glb", index=0, tester=tester), force="scene")
    assert set(scene.graph.nodes_geometry) == {"object", *tester.hand.link_names}


def test_ply_is_one_coloured_mesh_in_mm(sphere_grasp, tmp_path) -> None:
    import trimesh

    path = export_scene(sphere_grasp, tmp_path / "scene.ply")
    loaded = trimesh.load(path, force="mesh", process=False)
    hand = sphere_grasp.tester.hand
    ball = trimesh.creation.icosphere(subdivisions=2)
    n_vertices = (len(sphere_grasp.tester.mesh.vertices) + sum(len(m.vertices) for m in hand.link_meshes())
                  + sphere_grasp.num_contacts * len(ball.vertices))
    assert len(loaded.vertices) == n_vertices
    assert 150.0 < float(np.max(loaded.extents)) < 600.0  # millimetres
    fc = np.asarray(loaded.visual.face_colors)[:, :3].astype(int)
    assert len({tuple(c) for c in fc}) >= 4  # object, plastic, rubber, contacts


def test_glb_json_is_plain_gltf(sphere_grasp, tmp_path) -> None:
    """The GLB read as glTF 2.0 itself (no trimesh): named nodes, one named material each, metres."""
    import json
    import struct

    raw = export_scene(sphere_grasp, tmp_path / "scene.glb").read_bytes()
    magic, version, _ = struct.unpack("<4sII", raw[:12])
    assert (magic, version) == (b"glTF", 2)
    n, kind = struct.unpack("<I4s", raw[12:20])
    assert kind == b"JSON"
    gltf = json.loads(raw[20:20 + n])
    nodes = gltf["nodes"]
    names = [nd["name"] for nd in nodes]
    assert names[:2] == ["object", "palm"] and len(names) == len(set(names))
    for nd in nodes:
        prim = gltf["meshes"][nd["mesh"]]["primitives"][0]
        mat = gltf["materials"][prim["material"]]
        assert mat["name"] == nd["name"]
        rgba = mat["pbrMetallicRoughness"]["baseColorFactor"]
        assert len(rgba) == 4 and all(0.0 <= c <= 1.0 for c in rgba)
    obj = gltf["meshes"][nodes[0]["mesh"]]["primitives"][0]
    acc = gltf["accessors"][obj["attributes"]["POSITION"]]
    np.testing.assert_allclose(acc["max"], sphere_grasp.tester.mesh.vertices.max(axis=0) * 1e-3, atol=1e-6)
    assert gltf["scenes"][0]["extras"]["units"] == "m"


def test_render_hand(tmp_path) -> None:
    import matplotlib.image as mpimg

    from sqgrasp.viz import render_hand

    hand = sqgrasp.barrett_hand()
    img = mpimg.imread(render_hand(hand, tmp_path / "h.png", np.radians([60, 70, 70, 70]), width=240, height=180))
    assert img.shape[:2] == (180, 240)
    covered = np.any(img[..., :3] < 0.9, axis=-1).mean()
    assert 0.1 < covered < 0.9  # the hand fills a good part of the frame, framed with a margin
    assert not np.any(img[0, :, :3] < 0.9) and not np.any(img[-1, :, :3] < 0.9)  # nothing cut at the edges
    with pytest.raises(ValueError, match="dofs"):
        render_hand(hand, tmp_path / "bad.png", np.radians([60, 70, 70, 500]))
