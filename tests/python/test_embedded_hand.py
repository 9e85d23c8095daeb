"""The Barrett hand compiled into the C++ core (HandModel.barrett(), issue 23) against the one Python
reads from the shipped file (sqgrasp.barrett_hand()): the same model and the same grasp results, bit
for bit, so C++ users of the embedded copy and Python users of the file get identical answers."""
import numpy as np
import pytest

import sqgrasp
from sqgrasp import GraspTester, Superquadric, _core
from sqgrasp.hand import Hand, hands_dir


@pytest.fixture()
def no_override(monkeypatch):
    monkeypatch.delenv("SQGRASP_HANDS_DIR", raising=False)


def test_embedded_barrett_is_the_shipped_file(no_override):
    embedded = Hand(_core.HandModel.barrett())
    from_file = sqgrasp.barrett_hand()
    assert embedded.source == "<embedded barrett.json>"
    assert from_file.source == str(hands_dir() / "barrett.json")
    assert embedded.name == from_file.name and embedded.link_names == from_file.link_names
    assert np.array_equal(embedded.dof_limits, from_file.dof_limits)
    for a, b in zip(embedded.link_meshes(), from_file.link_meshes()):
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    dofs = np.radians([60.0, 70.0, 50.0, 30.0])
    assert np.array_equal(embedded.link_poses(dofs), from_file.link_poses(dofs))


def test_embedded_barrett_grasps_like_the_file(no_override):
    sq = Superquadric(1.0, 0.3)
    mesh = sq.mesh()
    eta, omega = np.meshgrid(np.linspace(-1.2, 1.2, 4), np.linspace(-3.0, 3.0, 5))
    points = np.array([sq.surface_point(e, o) for e, o in zip(eta.ravel(), omega.ravel())])
    normals = np.array([sq.normal(e, o) for e, o in zip(eta.ravel(), omega.ravel())])
    rolls = np.linspace(0.0, 2.0, len(points))
    spreads = np.linspace(0.0, np.pi / 2, len(points))
    a = GraspTester(Hand(_core.HandModel.barrett()), mesh).test_many(points, normals, rolls, spreads, threads=1)
    b = GraspTester(sqgrasp.barrett_hand(), mesh).test_many(points, normals, rolls, spreads, threads=1)
    assert np.array_equal(a.status, b.status)
    assert np.count_nonzero(a.quality) > 0  # some grasps hold, so the comparison means something
    for field in ("quality", "volume", "dofs", "joints", "palm_pose", "link_mask", "num_contacts"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field


def test_override_folder(tmp_path, monkeypatch):
    text = (hands_dir() / "barrett.json").read_text()
    (tmp_path / "barrett.json").write_text(text.replace('"name": "barrett"', '"name": "barrett-override"', 1))
    monkeypatch.setenv("SQGRASP_HANDS_DIR", str(tmp_path))
    h = _core.HandModel.barrett()
    assert (h.name, h.source) == ("barrett-override", str(tmp_path / "barrett.json"))
    assert _core.HandModel.default_hands_dir() == str(tmp_path)
    monkeypatch.setenv("SQGRASP_HANDS_DIR", str(tmp_path / "nowhere"))
    assert _core.HandModel.barrett().source == "<embedded barrett.json>"


def test_python_barrett_hand_follows_the_same_override(tmp_path, monkeypatch):
    import sqgrasp
    from sqgrasp.generation import tester_config

    text = (hands_dir() / "barrett.json").read_text()
    (tmp_path / "barrett.json").write_text(text.replace('"name": "barrett"', '"name": "barrett-override"', 1))
    monkeypatch.delenv("SQGRASP_HANDS_DIR", raising=False)
    shipped = sqgrasp.barrett_hand()
    assert shipped.name == "barrett" and sqgrasp.barrett_hand() is shipped  # loaded once
    sha_shipped = tester_config().hand_sha256
    monkeypatch.setenv("SQGRASP_HANDS_DIR", str(tmp_path))
    assert sqgrasp.barrett_hand().name == "barrett-override" == _core.HandModel.barrett().name
    assert tester_config().hand_sha256 != sha_shipped  # a dataset records the hand file it used
    monkeypatch.setenv("SQGRASP_HANDS_DIR", str(tmp_path / "nowhere"))
    assert sqgrasp.barrett_hand() is shipped
