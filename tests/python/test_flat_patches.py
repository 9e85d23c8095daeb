"""Flat contact patches on real (CAD-like) meshes: the palm resting on a face gives the corners of the
patch's 2-D hull (GraspIt!'s rule, graspit-facts.md §3.2), checked against the analytic overlap; and the
volume of a grasp with many patch corners is bounded in cost (quality.hpp, QualityOptions) while epsilon
stays exact.

Geometry: a grasp at the centre of an end face with the face normal puts the palm parallel to the face
(palm +y = object +X at a pole, palm +x = object +Y). The finger knuckles stand 12.8 mm above the palm
face from |palm x| = 12.6 mm outwards and the thumb's from palm y = -36.8 mm, so a face within
|Y| < 12.6, |X| < 26.5 touches only the palm face (x +-44, y +-26.5): the overlap is the whole face.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import sqgrasp
from sqgrasp import _core


@pytest.fixture(scope="module")
def hand():
    return sqgrasp.barrett_hand()


def make_tester(hand, tm, **kw):
    return sqgrasp.GraspTester(hand, sqgrasp.Mesh(np.asarray(tm.vertices), np.asarray(tm.faces)), **kw)


def same_points(got: np.ndarray, want: np.ndarray, tol: float = 1e-6) -> bool:
    """The two point sets are equal up to order (each point of one within tol of one of the other)."""
    if len(got) != len(want):
        return False
    d = np.linalg.norm(got[:, None, :] - want[None, :, :], axis=2)
    return bool(np.all(d.min(axis=0) <= tol) and np.all(d.min(axis=1) <= tol))


def palm_on_top(hand, tm, **kw):
    top = float(np.asarray(tm.vertices)[:, 2].max())
    r = make_tester(hand, tm, **kw).test([0.0, 0.0, top], [0.0, 0.0, 1.0], 0.0, 0.0)
    assert r.status == "ok"
    # the palm ended parallel to the face, within the contact threshold of it
    np.testing.assert_allclose(r.palm_pose[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)
    assert 0.0 < r.palm_pose[2, 3] - top < 0.2
    return r, top


def test_palm_on_a_box_face_gives_the_four_corners(hand) -> None:
    tm = trimesh.creation.box(extents=(40.0, 20.0, 100.0))
    r, top = palm_on_top(hand, tm)
    palm = r.contact_positions[r.contact_links == 0]
    want = np.array([[x, y, top] for x in (-20.0, 20.0) for y in (-10.0, 10.0)])
    assert same_points(palm, want), palm
    np.testing.assert_allclose(r.contact_normals[r.contact_links == 0], [[0.0, 0.0, -1.0]] * 4, atol=1e-12)


@pytest.mark.parametrize("sections", [12, 16])
def test_palm_on_a_cylinder_cap_gives_every_rim_corner(hand, sections: int) -> None:
    # Radius 10: rim edges of 5.2 and 3.9 mm, above the 3 mm merge radius, so every corner is a contact.
    # Before the merge kept hull points first, edge-crossing points inside the cap (same gap, earlier
    # by position) replaced corners within 3 mm of them: 4 of the 12 corners were wrong.
    tm = trimesh.creation.cylinder(radius=10.0, height=100.0, sections=sections)
    r, top = palm_on_top(hand, tm)
    palm = r.contact_positions[r.contact_links == 0]
    v = np.asarray(tm.vertices)
    rim = v[np.isclose(v[:, 2], top) & (np.linalg.norm(v[:, :2], axis=1) > 1.0)]
    assert len(rim) == sections
    assert same_points(palm, rim), palm


def clip(subject: np.ndarray, clipper: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the convex polygon `subject` cut by the convex, counter-clockwise `clipper`."""
    out = subject
    for a, b in zip(clipper, np.roll(clipper, -1, axis=0)):
        side = lambda p, a=a, b=b: (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])  # noqa: E731
        pts, out = out, []
        for p, q in zip(pts, np.roll(pts, -1, axis=0)):
            sp, sq = side(p), side(q)
            if sp >= 0:
                out.append(p)
            if (sp >= 0) != (sq >= 0):
                out.append(p + (q - p) * sp / (sp - sq))
        out = np.array(out)
    return out


def ccw(points: np.ndarray) -> np.ndarray:
    c = points.mean(axis=0)
    return points[np.argsort(np.arctan2(points[:, 1] - c[1], points[:, 0] - c[0]))]


# The cylinder: radius 40 mm, 48 sections; a grasp whose palm ends flat on the end cap, with
# the cap partly under the palm face (a 32-gon of radius 44.5 cut at |y| = 26.5).
CAP_GRASP = dict(point=[0.0, 20.0, 60.0], normal=[0.0, 0.0, 1.0], roll=np.radians(30), spread=np.radians(90))


def test_palm_on_a_large_cap_gives_the_corners_of_the_overlap(hand) -> None:
    tm = trimesh.creation.cylinder(radius=40.0, height=120.0, sections=48)
    r = make_tester(hand, tm).test(**CAP_GRASP)
    assert r.status == "ok" and 0.0 < r.palm_pose[2, 3] - 60.0 < 0.2
    palm = r.contact_positions[r.contact_links == 0]
    assert np.allclose(palm[:, 2], 60.0)
    # the overlap: the cap polygon cut by the palm face polygon, both in the object's XY plane
    v = np.asarray(tm.vertices)
    cap = ccw(v[np.isclose(v[:, 2], 60.0) & (np.linalg.norm(v[:, :2], axis=1) > 1.0)][:, :2])
    pv = np.asarray(hand._core.link_mesh(0)[0])
    face = pv[np.isclose(pv[:, 2], 0.0) & (np.abs(pv[:, 1]) <= 26.5 + 1e-9)]
    face_obj = (r.palm_pose[:3, :3] @ face.T).T + r.palm_pose[:3, 3]
    corners = clip(cap, ccw(face_obj[:, :2]))
    # drop the clipper's collinear artefacts (a cut point on a straight run is no corner)
    u = corners - np.roll(corners, 1, axis=0)
    w = np.roll(corners, -1, axis=0) - corners
    corners = corners[np.abs(u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]) > 1e-6]
    # GraspIt!'s rule: every contact is a corner of the patch, and every corner is a contact unless
    # another lies within the 3 mm merge radius of it
    d = np.linalg.norm(palm[:, None, :2] - corners[None, :, :], axis=2)
    assert d.min(axis=1).max() <= 1e-6, "a palm contact is not a corner of the overlap"
    assert d.min(axis=0).max() < 3.0, "a corner of the overlap has no contact within the merge radius"
    gaps = np.linalg.norm(palm[:, None] - palm[None], axis=2) + 1e9 * np.eye(len(palm))
    assert gaps.min() >= 3.0
    assert len(palm) >= 20


def test_volume_of_a_cap_grasp_is_bounded_and_epsilon_exact(hand) -> None:
    # A palm-on-cap grasp with more contacts than QualityOptions.volume_max_contacts (16): the tester's
    # volume is that of the thinned set, a lower bound within 1 % of the whole set's; epsilon is the
    # exact epsilon of every contact.
    tm = trimesh.creation.cylinder(radius=40.0, height=120.0, sections=48)
    t = make_tester(hand, tm)
    r = t.test(**CAP_GRASP)
    assert r.status == "ok" and len(r.contact_positions) > 16 and r.quality > 0
    c, radius = t.object_center, t.object_max_radius
    args = (r.contact_positions, r.contact_normals, r.contact_mu, c, radius, 8, _core.QualityMethod.Fast, True)
    links = r.contact_links.astype(int).tolist()
    bounded = _core.grasp_quality(*args, links)
    whole = _core.grasp_quality(*args, links, 0)  # no contact limit
    assert bounded.volume_contacts == 16 and whole.volume_contacts == len(links)
    assert r.volume == bounded.volume and r.quality == bounded.epsilon
    assert whole.volume * 0.99 <= bounded.volume <= whole.volume * (1 + 1e-6)
    # epsilon: exact, on every contact, whatever the volume does (the CGAL reference agrees)
    w = sqgrasp.quality.wrenches(r.contact_positions, r.contact_normals, r.contact_mu, c, radius)
    exact = _core.wrench_space_quality(w, _core.QualityMethod.Fast, False)
    assert bounded.epsilon == exact.epsilon == whole.epsilon
    ref = _core.wrench_space_quality(w, _core.QualityMethod.Hull, True)  # ~0.5 s
    assert bounded.epsilon == pytest.approx(ref.epsilon, abs=1e-9)
    # the whole set's volume from the joggled double hull: within 1e-6 of CGAL's exact one
    assert whole.volume_joggle in (0.0, 1e-7, 1e-6)
    assert whole.volume == pytest.approx(ref.volume, rel=1e-6)


def test_thinning_keeps_contacts_outside_flat_patches(hand) -> None:
    # 40 contacts on a flat disc (one patch) plus 3 on distinct curved spots: limit 10 thins the disc
    # to 7 corners and keeps the other three.
    k = 40
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    disc = np.c_[30 * np.cos(a), 30 * np.sin(a), np.full(k, 50.0)]
    others = np.array([[60.0, 0.0, 0.0], [-60.0, 10.0, 0.0], [0.0, -60.0, -20.0]])
    p = np.r_[disc, others]
    n = np.r_[np.tile([0.0, 0.0, -1.0], (k, 1)), -others / np.linalg.norm(others, axis=1, keepdims=True)]
    mu = np.r_[np.full(k, 0.2), np.full(3, 1.0)]
    links = [0] * k + [3, 6, 8]
    q = _core.grasp_quality(p, n, mu, np.zeros(3), 80.0, 8, _core.QualityMethod.Fast, True, links, 10)
    assert q.volume_contacts == 10
    full = _core.grasp_quality(p, n, mu, np.zeros(3), 80.0, 8, _core.QualityMethod.Fast, True, links, 0)
    assert 0 < q.volume <= full.volume * (1 + 1e-6)
    assert q.epsilon == full.epsilon
