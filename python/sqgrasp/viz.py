"""Pictures and scenes of grasps.

- `grasp_view(result, index=None, tester=None)` turns what a grasp left behind — a `GraspResult`, or row
  `index` of a `test_many` `BatchResult` together with the `GraspTester` that ran the batch — into a
  `GraspView`: the hand, the object mesh, the final palm pose and joints, and the contacts (a batch has
  them only when it ran with `contacts=True`). No grasp is re-tested.
- `grasp_image` renders a view to an `Image` (RGB pixels, the body seen at each pixel, its depth, the
  camera): a small numpy z-buffer rasteriser with orthographic projection, flat Lambert shading,
  2x2 supersampling and dark outlines between bodies. Occlusion is exact per pixel: object, hand links
  and the contact markers (small spheres at the contact points, rasterised into the same depth buffer)
  hide each other as they do in space, so a contact on the far side of the object is not drawn.
  (matplotlib's 3-D axes sort whole collections, or faces by their centroids, which is wrong wherever a
  large box face and small object facets overlap in depth.)
- `render_validation` draws a dynamic validation (a `sqgrasp.dynamics.trajectory`) as a strip of frames:
  the hand at rest, the object where it was relative to the palm at evenly spaced times.
- `render_grasp` and `render_hand` write such a picture to PNG (matplotlib only for the title text);
  `fit_image` / `render_fit` draw a superquadric fit the same way: the fitted surfaces and the cloud's
  points as small spheres coloured by part.
- `export_scene` writes the scene as GLB (glTF 2.0 binary: one node per body — `object`, each hand link by
  its name, `contact_<k>_<link>` per contact marker — each with its own named material colour, in metres,
  glTF's unit) or as one coloured PLY mesh (millimetres unless `units` says otherwise).
- `scene` (from `sqgrasp.scene`) returns the interactive plotly Figure of a grasp, plan, hand or object;
  `fig.write_html(path)` writes a page that opens offline. Grasp results, GraspViews and hands display that
  scene by themselves in Jupyter (`_repr_mimebundle_`, attached below; plotly needed), and so do plans
  (PlanTestResult, CandidateResult, PlannedGrasp) in IPython (a printer registered by type name).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validate import finite_array, integer, real
from .mesh import Mesh

from .scene import repr_mimebundle, scene, write_page

__all__ = ["GraspView", "Image", "export_scene", "fit_image", "grasp_image", "grasp_view", "render_fit", "render_grasp",
           "render_hand", "render_validation", "scene", "write_page"]

_HAND_COLORS = {"plastic": (0.55, 0.58, 0.62), "rubber": (0.18, 0.18, 0.2), "wood": (0.6, 0.45, 0.3),
                "metal": (0.7, 0.7, 0.75)}
_DEFAULT_LINK_COLOR = (0.6, 0.6, 0.6)
_OBJECT_COLOR = (0.45, 0.62, 0.85)
_CONTACT_COLOR = (0.86, 0.1, 0.1)
_PART_COLORS = ((0.85, 0.58, 0.33), (0.47, 0.73, 0.47), (0.73, 0.47, 0.73), (0.78, 0.78, 0.35), (0.35, 0.75, 0.78))
_OUTLIER_COLOR = (0.55, 0.55, 0.55)
_BACKGROUND = (1.0, 1.0, 1.0)
_OUTLINE = (0.12, 0.12, 0.14)
_UNITS = {"m": 1e-3, "cm": 0.1, "mm": 1.0}

BACKGROUND_ID = -1
"""`Image.body` value where no body is seen."""
OBJECT_ID = 0
"""`Image.body` value of the object; hand link b (palm first) is 1 + b, contact k is 1 + num_links + k."""


@dataclass(frozen=True, eq=False)
class GraspView:
    """One grasp's final state as pictures and scenes need it (object frame, mm, rad).

    `contact_positions` (K, 3) and `contact_links` (K,) (hand link index per contact) are empty when
    `contacts_known` is False (a batch run without `contacts=True`); `contact_normals` (K, 3, unit, into
    the object) and `contact_mu` (K,) are None when not known."""

    hand: Any
    mesh: Mesh
    palm_pose: NDArray[np.float64]
    joints: NDArray[np.float64]
    dofs: NDArray[np.float64]
    contact_positions: NDArray[np.float64]
    contact_links: NDArray[np.int32]
    contacts_known: bool
    quality: float
    status: str
    contact_normals: NDArray[np.float64] | None = None
    contact_mu: NDArray[np.float64] | None = None
    index: int | None = None
    """The batch row this grasp is (None for a single GraspResult)."""

    def __repr__(self) -> str:
        row = "" if self.index is None else f"row {self.index}: "
        contacts = f"{len(self.contact_positions)} contacts" if self.contacts_known else "contacts not kept"
        return f"GraspView({row}{self.status}, epsilon {self.quality:.4g}, {contacts}, hand {self.hand.name!r})"

    def link_meshes(self) -> list[Mesh]:
        """The hand's link meshes moved to their final poses (object frame, mm), palm first."""
        return _world_hand_meshes(self.hand, self.joints, self.palm_pose)


def _world_hand_meshes(hand: Any, joints: Any, palm_pose: Any) -> list[Mesh]:
    poses = hand.link_poses_from_joints(joints, palm_pose)
    return [Mesh(m.vertices @ T[:3, :3].T + T[:3, 3], m.faces) for m, T in zip(hand.link_meshes(), poses)]


def grasp_view(result: Any, index: int | None = None, tester: Any = None) -> GraspView:
    """The `GraspView` of `result`: a GraspResult (from GraspTester.test or test_pose; `index` and `tester`
    must be left out), or a BatchResult from `tester.test_many` with the row `index` (negative counts from
    the end); `tester` may be left out for a batch from GraspTester.test_many, which records it."""
    from .tester import STATUS_NAMES, BatchResult, GraspResult, GraspTester

    if isinstance(result, GraspView):
        if index is not None or tester is not None:
            raise TypeError("index and tester are for a BatchResult; result is already a GraspView")
        return result
    if isinstance(result, GraspResult):
        if index is not None:
            raise TypeError(f"index = {index!r} is only for a BatchResult; result is one GraspResult")
        own = result.tester
        if own is None:
            raise TypeError("result is a GraspResult without its tester; pass one from GraspTester.test or test_pose")
        if tester is not None and tester is not own:
            raise ValueError("tester is not the GraspTester that produced result; leave it out for a GraspResult")
        return GraspView(own.hand, own.mesh, np.asarray(result.palm_pose), np.asarray(result.joints),
                         np.asarray(result.dofs), np.asarray(result.contact_positions).reshape(-1, 3),
                         np.asarray(result.contact_links, dtype=np.int32), True, float(result.quality),
                         str(result.status), np.asarray(result.contact_normals).reshape(-1, 3),
                         np.asarray(result.contact_mu, dtype=np.float64).ravel())
    if isinstance(result, BatchResult):
        n = len(result)
        if index is None:
            raise TypeError(f"index is required with a BatchResult: an integer, -{n} <= index < {n}")
        i = integer("index", index, low=-n, high=n - 1)
        i = i + n if i < 0 else i
        own = getattr(result, "tester", None)
        if tester is None:
            tester = own  # a batch from GraspTester.test_many knows its tester
        elif isinstance(tester, GraspTester) and own is not None and tester is not own:
            raise ValueError("tester is not the GraspTester that produced the batch; leave it out")
        if not isinstance(tester, GraspTester):
            raise TypeError("tester must be the GraspTester whose test_many produced the batch, got "
                            f"{type(tester).__name__}")
        hand = tester.hand
        if result.joints.shape[1:] != (hand.num_joints,) or result.dofs.shape[1:] != (hand.num_dofs,):
            raise ValueError(f"tester's hand has {hand.num_joints} joints and {hand.num_dofs} DOFs but the batch "
                             f"holds {result.joints.shape[1:]} joints and {result.dofs.shape[1:]} DOFs per grasp: "
                             "pass the tester that ran the batch")
        c = result.contacts
        nrm = mu = None
        if c is None:
            pos, links, known = np.zeros((0, 3)), np.zeros(0, dtype=np.int32), False
        else:
            rows = np.flatnonzero(np.asarray(c["grasp"]) == i)
            pos = np.asarray(c["position"])[rows].reshape(-1, 3)
            links = np.asarray(c["link"], dtype=np.int32)[rows]
            if "normal" in c and "mu" in c:
                nrm = np.asarray(c["normal"])[rows].reshape(-1, 3)
                mu = np.asarray(c["mu"], dtype=np.float64)[rows]
            known = True
        code = int(result.status[i])
        status = STATUS_NAMES[code] if 0 <= code < len(STATUS_NAMES) else str(code)
        return GraspView(hand, tester.mesh, np.asarray(result.palm_pose[i]), np.asarray(result.joints[i]),
                         np.asarray(result.dofs[i]), pos, links, known, float(result.quality[i]), status,
                         nrm, mu, i)
    raise TypeError("result must be a GraspResult (GraspTester.test/test_pose), a BatchResult "
                    f"(GraspTester.test_many, with index and tester) or a GraspView, got {type(result).__name__}")


# ----------------------------------------------------------------------------------------------------
# The rasteriser


@dataclass(frozen=True, eq=False)
class Image:
    """A rendered picture. `rgb` (H, W, 3) uint8; `body` (H, W) int32 — the body whose surface is nearest
    the camera at each pixel centre (BACKGROUND_ID, OBJECT_ID, 1 + link index, or 1 + num_links + contact
    index; for a fit, see fit_image), named by `body_names`; `depth` (H, W) along `view` (mm, larger is nearer, -inf on background). The camera is
    orthographic: it looks along -`view`; screen right is `right`, up is `up`; `scale` pixels per mm;
    `center` (3,) is the world point at the image centre."""

    rgb: NDArray[np.uint8]
    body: NDArray[np.int32]
    depth: NDArray[np.float64]
    right: NDArray[np.float64]
    up: NDArray[np.float64]
    view: NDArray[np.float64]
    center: NDArray[np.float64]
    scale: float
    body_names: tuple[str, ...]

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return (int(self.rgb.shape[0]), int(self.rgb.shape[1]))

    def project(self, points: Any) -> NDArray[np.float64]:
        """(N, 2) pixel coordinates (column, row; pixel (r, c) spans [c, c+1) x [r, r+1)) of (N, 3) points."""
        p = finite_array("points", points, shape=(None, 3)) - self.center
        h, w = self.shape
        return np.column_stack([w / 2 + self.scale * (p @ self.right), h / 2 - self.scale * (p @ self.up)])

    def ray(self, row: float, col: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(origin, direction) of the camera ray through image position (`row`, `col`) (pixel centres at
        +0.5): origin in the plane through `center`, direction -view."""
        h, w = self.shape
        o = self.center + ((col - w / 2) / self.scale) * self.right + ((h / 2 - row) / self.scale) * self.up
        return o, -self.view


def _camera(elev: float, azim: float) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """right, up, view (toward the camera) for matplotlib's elev/azim convention (degrees)."""
    e, a = np.deg2rad(elev), np.deg2rad(azim)
    view = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    up = np.cross(view, right)
    return right, up, view


def _rasterize(tris: NDArray[np.float64], tri_body: NDArray[np.int32], tri_rgb: NDArray[np.float64],
               spheres: NDArray[np.float64], sphere_r: float, sphere_body: NDArray[np.int32],
               sphere_rgb: NDArray[np.float64], right: NDArray[np.float64], up: NDArray[np.float64], view: NDArray[np.float64],
               light: NDArray[np.float64], center: NDArray[np.float64], scale: float, w: int, h: int
               ) -> tuple[NDArray[np.float64], NDArray[np.int32], NDArray[np.float64]]:
    """Z-buffer the triangles (T, 3, 3) and spheres (S, 3; colours `sphere_rgb` (S, 3)) into (h, w)
    colour, body and depth buffers. Pixel (r, c) samples the point at its centre (c + 0.5, r + 0.5)."""
    depth = np.full((h, w), -np.inf)
    body = np.full((h, w), BACKGROUND_ID, dtype=np.int32)
    rgb = np.empty((h, w, 3))
    rgb[:] = _BACKGROUND
    rel = tris - center
    sx = w / 2 + scale * (rel @ right)            # (T, 3) screen x of each corner
    sy = h / 2 - scale * (rel @ up)               # (T, 3) screen y (down)
    sz = rel @ view                               # (T, 3) depth, larger is nearer
    # Signed area in screen space (y down): > 0 for faces turned toward the camera (counter-clockwise seen
    # from outside in world terms appears clockwise here). Back faces of closed meshes are never visible.
    area = (sx[:, 1] - sx[:, 0]) * (sy[:, 2] - sy[:, 0]) - (sx[:, 2] - sx[:, 0]) * (sy[:, 1] - sy[:, 0])
    front = area < -1e-12
    x0 = np.clip(np.floor(sx.min(axis=1) - 0.5).astype(np.int64) + 1, 0, w)
    x1 = np.clip(np.floor(sx.max(axis=1) - 0.5).astype(np.int64) + 1, 0, w)
    y0 = np.clip(np.floor(sy.min(axis=1) - 0.5).astype(np.int64) + 1, 0, h)
    y1 = np.clip(np.floor(sy.max(axis=1) - 0.5).astype(np.int64) + 1, 0, h)
    for t in np.flatnonzero(front & (x1 > x0) & (y1 > y0)):
        xs = np.arange(x0[t], x1[t]) + 0.5
        ys = np.arange(y0[t], y1[t]) + 0.5
        ax_, ay_, bx, by, cx, cy = sx[t, 0], sy[t, 0], sx[t, 1], sy[t, 1], sx[t, 2], sy[t, 2]
        # Barycentric weights: edge functions over the signed area.
        a = area[t]
        w0 = ((cx - bx) * (ys[:, None] - by) - (cy - by) * (xs[None, :] - bx)) / a
        w1 = ((ax_ - cx) * (ys[:, None] - cy) - (ay_ - cy) * (xs[None, :] - cx)) / a
        w2 = 1.0 - w0 - w1
        inside = (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
        if not inside.any():
            continue
        z = w0 * sz[t, 0] + w1 * sz[t, 1] + w2 * sz[t, 2]
        sub = depth[y0[t]:y1[t], x0[t]:x1[t]]
        upd = inside & (z > sub)
        sub[upd] = z[upd]
        body[y0[t]:y1[t], x0[t]:x1[t]][upd] = tri_body[t]
        rgb[y0[t]:y1[t], x0[t]:x1[t]][upd] = tri_rgb[t]
    # Spheres: depth of the front surface d + sqrt(r^2 - rho^2), shaded by its normal.
    rp = scale * sphere_r
    for k, c in enumerate(spheres):
        rel_c = c - center
        px, py, pz = w / 2 + scale * (rel_c @ right), h / 2 - scale * (rel_c @ up), rel_c @ view
        cx0, cx1 = max(int(np.floor(px - rp)), 0), min(int(np.ceil(px + rp)) + 1, w)
        cy0, cy1 = max(int(np.floor(py - rp)), 0), min(int(np.ceil(py + rp)) + 1, h)
        if cx1 <= cx0 or cy1 <= cy0:
            continue
        dx = (np.arange(cx0, cx1) + 0.5 - px)[None, :] / rp
        dy = (np.arange(cy0, cy1) + 0.5 - py)[:, None] / rp
        rho2 = dx * dx + dy * dy
        inside = rho2 <= 1.0
        nz = np.sqrt(np.clip(1.0 - rho2, 0.0, 1.0))
        z = pz + sphere_r * nz
        sub = depth[cy0:cy1, cx0:cx1]
        upd = inside & (z > sub)
        sub[upd] = z[upd]
        body[cy0:cy1, cx0:cx1][upd] = sphere_body[k]
        n_world = dx[..., None] * right - dy[..., None] * up + nz[..., None] * view
        lam = np.clip(n_world @ light, 0.0, 1.0)
        shade = sphere_rgb[k] * (0.45 + 0.55 * lam[..., None])
        rgb[cy0:cy1, cx0:cx1][upd] = np.clip(shade, 0, 1)[upd]
    return rgb, body, depth


def _outline(rgb: NDArray[np.float64], body: NDArray[np.int32], width: int) -> NDArray[np.float64]:
    """Darken pixels where the body seen changes (silhouettes, link boundaries) over `width` pixels."""
    edge = np.zeros(body.shape, dtype=bool)
    edge[:, 1:] |= body[:, 1:] != body[:, :-1]
    edge[1:, :] |= body[1:, :] != body[:-1, :]
    if width > 1:
        grown = edge.copy()
        for sh in range(1, width):
            grown[:, sh:] |= edge[:, :-sh]
            grown[sh:, :] |= edge[:-sh, :]
        edge = grown
    out = rgb.copy()
    out[edge] = _OUTLINE
    return out


def _render(bodies: list[tuple[Mesh, Sequence[float]]], names: Sequence[str], contacts: NDArray[np.float64], *,
            width: int, height: int, elev: float, azim: float, contact_radius: float | None,
            supersample: int, sphere_colors: NDArray[np.float64] | None = None, radius_name: str = "contact_radius",
            radius_share: float = 0.018, outline_spheres: bool = True,
            frame_points: NDArray[np.float64] | None = None) -> Image:
    """Render `bodies` (meshes and colours) and spheres at `contacts` (red, or `sphere_colors` (S, 3)) of
    radius `contact_radius` mm (default `radius_share` of the scene's diagonal). `outline_spheres=False`
    draws no outline where one sphere meets another (a dense cloud would be all outline). `frame_points`
    (P, 3) are framed too (not drawn): pictures framed alike share them."""
    width = integer("width", width, low=16, high=8192)
    height = integer("height", height, low=16, high=8192)
    elev = real("elev", elev, low=-90, high=90)
    azim = real("azim", azim)
    supersample = integer("supersample", supersample, low=1, high=4)
    right, up, view = _camera(elev, azim)
    light = view + 0.55 * up - 0.25 * right
    light /= np.linalg.norm(light)
    tris, tri_body, tri_rgb = [], [], []
    for b, (m, color) in enumerate(bodies):
        t = m.vertices[m.faces]
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        lam = np.clip(n @ light, 0.0, 1.0)
        tris.append(t)
        tri_body.append(np.full(len(t), b, dtype=np.int32))
        tri_rgb.append(np.clip(np.asarray(color)[None, :] * (0.3 + 0.7 * lam[:, None]), 0, 1))
    t_all = np.concatenate(tris) if tris else np.zeros((0, 3, 3))
    extra = [] if frame_points is None else [np.asarray(frame_points, dtype=np.float64).reshape(-1, 3)]
    all_v = np.concatenate([m.vertices for m, _ in bodies] + [contacts.reshape(-1, 3)] + extra)
    lo, hi = all_v.min(axis=0), all_v.max(axis=0)
    if contact_radius is None:
        r_c = radius_share * float(np.linalg.norm(hi - lo))
    else:
        r_c = real(radius_name, contact_radius, low=0.0, low_open=True)
    n_s = len(contacts.reshape(-1, 3))
    s_rgb = np.tile(_CONTACT_COLOR, (n_s, 1)) if sphere_colors is None else np.asarray(sphere_colors).reshape(n_s, 3)
    # Frame the projected scene (with the contact spheres) with a 4 % margin.
    u, v = all_v @ right, all_v @ up
    su, sv = max(u.max() - u.min(), 1e-9) + 2 * r_c, max(v.max() - v.min(), 1e-9) + 2 * r_c
    center = (0.5 * (u.max() + u.min()) * right + 0.5 * (v.max() + v.min()) * up
              + float(all_v.mean(axis=0) @ view) * view)
    W, H = width * supersample, height * supersample
    scale = 0.92 * min(W / su, H / sv)
    n_links = len(bodies)
    rgb, body, depth = _rasterize(t_all, np.concatenate(tri_body) if tri_body else np.zeros(0, np.int32),
                                  np.concatenate(tri_rgb) if tri_rgb else np.zeros((0, 3)), contacts.reshape(-1, 3),
                                  r_c, n_links + np.arange(n_s, dtype=np.int32), s_rgb, right, up, view, light,
                                  center, scale, W, H)
    edges = body if outline_spheres else np.minimum(body, n_links)  # every sphere one body for the outlines
    rgb = _outline(rgb, edges, supersample)
    s = supersample
    if s > 1:
        rgb = rgb.reshape(height, s, width, s, 3).mean(axis=(1, 3))
        # The body and depth at each output pixel's centre sample (the one nearest the centre).
        body = body[s // 2::s, s // 2::s]
        depth = depth[s // 2::s, s // 2::s]
    out_rgb = np.round(np.clip(rgb, 0, 1) * 255).astype(np.uint8)
    return Image(out_rgb, body, depth, right, up, view, center, scale / s,
                 tuple(names))


def _view_bodies(view: GraspView) -> tuple[list[tuple[Mesh, Sequence[float]]], list[str]]:
    bodies: list[tuple[Mesh, Sequence[float]]] = [(view.mesh, _OBJECT_COLOR)]
    for m, mat in zip(view.link_meshes(), view.hand.link_materials):
        bodies.append((m, _HAND_COLORS.get(mat, _DEFAULT_LINK_COLOR)))
    return bodies, ["object"] + list(view.hand.link_names)


def _contacts_to_draw(view: GraspView, show_contacts: bool | None) -> NDArray[np.float64]:
    if show_contacts is None:
        return view.contact_positions if view.contacts_known else np.zeros((0, 3))
    if not isinstance(show_contacts, (bool, np.bool_)):
        raise TypeError(f"show_contacts must be True, False or None, got {type(show_contacts).__name__} "
                        f"{show_contacts!r}")
    if show_contacts and not view.contacts_known:
        raise ValueError("show_contacts = True but the batch was run without contacts: rerun test_many with "
                         "contacts=True, or pass show_contacts=None or False")
    return view.contact_positions if show_contacts else np.zeros((0, 3))


def grasp_image(result: Any, *, index: int | None = None, tester: Any = None, width: int = 640, height: int = 480,
                elev: float = 25.0, azim: float = -60.0, show_contacts: bool | None = None,
                contact_radius: float | None = None, supersample: int = 2) -> Image:
    """Render the hand at a grasp's final pose around the object (see `grasp_view` for `result`, `index`,
    `tester`). `elev`/`azim` in degrees as matplotlib's view_init; contacts are red spheres of
    `contact_radius` mm (default 1.8 % of the scene's diagonal) occluded like any other body;
    `show_contacts` None draws them when known, True requires them, False leaves them out."""
    view = grasp_view(result, index, tester)
    bodies, names = _view_bodies(view)
    contacts = _contacts_to_draw(view, show_contacts)
    links = view.hand.link_names
    names += [f"contact_{k}_{links[b] if 0 <= b < len(links) else b}" for k, b in
              enumerate(view.contact_links[:len(contacts)])]
    return _render(bodies, names, contacts, width=width, height=height, elev=elev, azim=azim,
                   contact_radius=contact_radius, supersample=supersample)


def _save_png(image: Image, path: str | os.PathLike[str], title: str | None) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if title is not None and not isinstance(title, str):
        raise TypeError(f"title must be a str or None, got {type(title).__name__} {title!r}")
    h, w = image.shape
    title_px = 24 if title else 0
    dpi = 100
    fig = plt.figure(figsize=(w / dpi, (h + title_px) / dpi), dpi=dpi, facecolor="white")
    fig.figimage(image.rgb, xo=0, yo=0, origin="upper")
    if title:
        fig.text(0.5, 1 - (title_px / 2) / (h + title_px), title, ha="center", va="center", fontsize=9)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, facecolor="white")
    plt.close(fig)
    return out


def render_grasp(result: Any, path: str | os.PathLike[str], *, index: int | None = None, tester: Any = None,
                 width: int = 640, height: int = 480, elev: float = 25.0, azim: float = -60.0,
                 title: str | None = None, show_contacts: bool | None = None,
                 contact_radius: float | None = None) -> Path:
    """A PNG of the hand at a grasp's final pose around the object with its contacts as red spheres:
    `result` a GraspResult, or a BatchResult with `index` and the `tester` that ran it (grasp_view). The
    picture is `width` x `height` pixels, plus 24 rows above for `title` when given; see grasp_image."""
    image = grasp_image(result, index=index, tester=tester, width=width, height=height, elev=elev, azim=azim,
                        show_contacts=show_contacts, contact_radius=contact_radius)
    return _save_png(image, path, title)


def render_validation(trajectory: Any, path: str | os.PathLike[str], *, frames: int = 6, width: int = 240,
                      height: int = 240, elev: float = 25.0, azim: float = -60.0, title: str | None = None) -> Path:
    """A PNG strip of `frames` pictures of a dynamic validation (a sqgrasp.dynamics.Trajectory, from
    `sqgrasp.dynamics.trajectory`): the hand drawn at rest where the kinematic grasp left it and the object
    where it was relative to the palm at evenly spaced recorded times, the first and last included, each
    `width` x `height` pixels and labelled with its time and phase; all framed alike. The title (default:
    the outcome, its phase and the final displacement) goes above."""
    from .dynamics import OUTCOME_NAMES, Trajectory

    if not isinstance(trajectory, Trajectory):
        raise TypeError(f"trajectory must be a sqgrasp.dynamics.Trajectory (sqgrasp.dynamics.trajectory), got "
                        f"{type(trajectory).__name__}")
    frames = integer("frames", frames, low=2, high=24)
    tester = trajectory.tester
    k = np.unique(np.round(np.linspace(0, len(trajectory) - 1, min(frames, len(trajectory)))).astype(int))
    hand = tester.hand
    hand_bodies = [(m, _HAND_COLORS.get(mat, _DEFAULT_LINK_COLOR)) for m, mat in
                   zip(_world_hand_meshes(hand, trajectory.joints, trajectory.palm_pose), hand.link_materials)]
    poses = trajectory.object_poses()[k]
    v = tester.mesh.vertices
    objects = [Mesh(v @ T[:3, :3].T + T[:3, 3], tester.mesh.faces) for T in poses]
    every = np.concatenate([m.vertices for m in objects])
    lo, hi = every.min(axis=0), every.max(axis=0)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    names = ["object"] + list(hand.link_names)
    strips = [_render([(m, _OBJECT_COLOR)] + hand_bodies, names, np.zeros((0, 3)), width=width, height=height,
                      elev=elev, azim=azim, contact_radius=None, supersample=2, frame_points=corners).rgb
              for m in objects]
    rgb = np.concatenate(strips, axis=1)
    r = trajectory.result
    if title is None:
        title = (f"{OUTCOME_NAMES[int(r.outcome[0])]} ({r.phase_names[0]}), displacement "
                 f"{float(r.displacement[0]):.1f} mm relative to the palm; protocol {r.options.protocol}")
    labels = [f"{trajectory.time[i]:.2f} s, {trajectory.phase_names[i]}" for i in k]
    return _save_strip(rgb, width, labels, path, title)


def _save_strip(rgb: NDArray[np.uint8], frame_width: int, labels: Sequence[str], path: str | os.PathLike[str],
                title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if not isinstance(title, str):
        raise TypeError(f"title must be a str or None, got {type(title).__name__} {title!r}")
    h, w = rgb.shape[:2]
    top, bottom, dpi = 24, 18, 100
    fig = plt.figure(figsize=(w / dpi, (h + top + bottom) / dpi), dpi=dpi, facecolor="white")
    fig.figimage(rgb, xo=0, yo=bottom, origin="upper")
    total = h + top + bottom
    fig.text(0.5, 1 - (top / 2) / total, title, ha="center", va="center", fontsize=9)
    for j, label in enumerate(labels):
        fig.text((j + 0.5) * frame_width / w, (bottom / 2) / total, label, ha="center", va="center", fontsize=8)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, facecolor="white")
    plt.close(fig)
    return out


def render_hand(hand: Any, path: str | os.PathLike[str], dofs: Any = None, *, palm_pose: Any = None,
                width: int = 640, height: int = 480, elev: float = 25.0, azim: float = -60.0,
                title: str | None = None) -> Path:
    """A PNG of the hand alone at DOF values `dofs` (rad, or mm per `hand.dof_units`; default: open),
    rigidly coupled, palm at `palm_pose` (default identity)."""
    d = np.zeros(len(hand.dof_names)) if dofs is None else dofs
    joints = hand.joint_values(d)
    pose = np.eye(4) if palm_pose is None else palm_pose
    bodies = [(m, _HAND_COLORS.get(mat, _DEFAULT_LINK_COLOR))
              for m, mat in zip(_world_hand_meshes(hand, joints, pose), hand.link_materials)]
    image = _render(bodies, list(hand.link_names), np.zeros((0, 3)), width=width, height=height, elev=elev,
                    azim=azim, contact_radius=None, supersample=2)
    return _save_png(image, path, title)


def fit_image(fit: Any, *, width: int = 640, height: int = 480, elev: float = 25.0, azim: float = -60.0,
              point_radius: float | None = None, resolution: int = 40, supersample: int = 2) -> Image:
    """Render a superquadric fit: each fitted surface (`resolution` x `resolution` mesh) and the cloud's
    points as small spheres (`point_radius` mm, default 0.45 % of the scene's diagonal) in the colour of
    their part (darker), outliers grey, all occluding each other as in space. `fit`: a FitRecord
    (sqgrasp.fit.load_fit), a SuperquadricFit or a multi-part result (surfaces only: they keep no points).
    In `Image.body`, part k is k and point i of `fit.cloud` is (number of parts) + i (`body_names`: "part
    k", "point i (part k)" or "point i (outlier)")."""
    from .fit_io import as_record

    rec = as_record(fit)
    bodies: list[tuple[Mesh, Sequence[float]]] = [
        (p.mesh(resolution), _PART_COLORS[k % len(_PART_COLORS)]) for k, p in enumerate(rec.parts)]
    names = [f"part {k}" for k in range(len(rec.parts))]
    points = np.zeros((0, 3)) if rec.cloud is None else rec.cloud
    labels = np.zeros(0, dtype=np.int64) if rec.labels is None else rec.labels
    colors = np.array([_OUTLIER_COLOR if k < 0 else np.asarray(_PART_COLORS[k % len(_PART_COLORS)]) * 0.45
                       for k in labels]).reshape(-1, 3)
    names += [f"point {i} ({'outlier' if k < 0 else f'part {k}'})" for i, k in enumerate(labels.tolist())]
    return _render(bodies, names, points, width=width, height=height, elev=elev, azim=azim,
                   contact_radius=point_radius, supersample=supersample, sphere_colors=colors,
                   radius_name="point_radius", radius_share=0.0045, outline_spheres=False)


def render_fit(fit: Any, path: str | os.PathLike[str], *, width: int = 640, height: int = 480, elev: float = 25.0,
               azim: float = -60.0, title: str | None = None, point_radius: float | None = None,
               resolution: int = 40) -> Path:
    """A PNG of a superquadric fit: its surfaces and the cloud's points (see fit_image); 24 rows more
    above for `title` when given."""
    image = fit_image(fit, width=width, height=height, elev=elev, azim=azim, point_radius=point_radius,
                      resolution=resolution)
    return _save_png(image, path, title)


# ----------------------------------------------------------------------------------------------------
# Scene files


def export_scene(result: Any, path: str | os.PathLike[str], *, index: int | None = None, tester: Any = None,
                 units: str | None = None, show_contacts: bool | None = None,
                 contact_radius: float = 3.0) -> Path:
    """Write the object, the hand at a grasp's final pose and its contacts (see grasp_view for `result`,
    `index`, `tester`) as a scene file for any 3-D viewer.

    .glb: one node per body — `object`, each hand link by its name (`palm`, `finger1_knuckle`, ...) and
    `contact_<k>_<link>` per contact (an icosphere of `contact_radius` mm) — each with its own material
    (named as the node) and colour; coordinates in metres by default (glTF's unit). .ply: one mesh with
    per-face colours, millimetres by default. `units` ("m", "cm", "mm") overrides either default.
    `show_contacts` as in grasp_image."""
    import trimesh

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in (".glb", ".ply"):
        raise ValueError(f"path = {str(path)!r} has an unsupported extension: allowed .glb, .ply")
    if units is None:
        units = "m" if ext == ".glb" else "mm"
    if not isinstance(units, str) or units not in _UNITS:
        raise ValueError(f"units = {units!r} is not a length unit: allowed {', '.join(_UNITS)}")
    k = _UNITS[units]
    r_c = real("contact_radius", contact_radius, low=0.0, low_open=True)
    view = grasp_view(result, index, tester)
    bodies, names = _view_bodies(view)
    contacts = _contacts_to_draw(view, show_contacts)
    links = view.hand.link_names
    parts: list[tuple[str, Any, Sequence[float]]] = []
    for name, (m, color) in zip(names, bodies):
        parts.append((name, trimesh.Trimesh(m.vertices * k, m.faces, process=False), color))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=r_c * k)
    for j, (c, b) in enumerate(zip(contacts, view.contact_links)):
        link = links[b] if 0 <= b < len(links) else str(b)
        parts.append((f"contact_{j}_{link}", trimesh.Trimesh(ball.vertices + c * k, ball.faces, process=False),
                      _CONTACT_COLOR))
    p.parent.mkdir(parents=True, exist_ok=True)
    if ext == ".ply":
        meshes = []
        for _, tm, color in parts:
            tm.visual.face_colors = np.tile(np.round(np.array(list(color) + [1.0]) * 255).astype(np.uint8),
                                            (len(tm.faces), 1))
            meshes.append(tm)
        trimesh.util.concatenate(meshes).export(p)
        return p
    from trimesh.visual.material import PBRMaterial
    from trimesh.visual.texture import TextureVisuals

    scene = trimesh.Scene()
    for name, tm, color in parts:
        tm.visual = TextureVisuals(material=PBRMaterial(
            name=name, baseColorFactor=np.round(np.array(list(color) + [1.0]) * 255).astype(np.uint8),
            metallicFactor=0.0, roughnessFactor=0.7))
        scene.add_geometry(tm, node_name=name, geom_name=name)
    scene.metadata.update({"units": units, "quality": view.quality, "status": view.status})
    scene.export(p)
    return p


# ----------------------------------------------------------------------------------------------------
# Notebooks: the objects that have a scene show it by themselves (plotly's renderers decide the format).


# Plans live in sqgrasp.planner (which imports scikit-learn, about a second) and sqgrasp.planning (which
# imports this module's package), so neither is imported here: in IPython the plan types get a printer
# registered by name, used once their module is imported.
_PLAN_TYPES = (("sqgrasp.planner", "PlanTestResult"), ("sqgrasp.planner", "CandidateResult"),
               ("sqgrasp.planner", "PlannedGrasp"), ("sqgrasp.planning", "PlannedObjectGrasp"))


def _attach_notebook_reprs() -> None:
    from . import fit
    from .hand import Hand
    from .tester import GraspResult

    # fits: one superquadric, and several (sqgrasp.fit.superquadrics' result, where this sqgrasp has it)
    fits = (fit.SuperquadricFit, getattr(fit, "MultiSuperquadricFit", None))
    for cls in (GraspResult, GraspView, Hand, *(c for c in fits if c is not None)):
        if "_repr_mimebundle_" not in cls.__dict__:
            cls._repr_mimebundle_ = repr_mimebundle  # type: ignore[attr-defined]
    register_ipython()


def register_ipython(shell: Any = None) -> bool:
    """Register the plan types' scene with the IPython `shell` (default: the running one, if any); returns
    whether there was one. Called on import; call it again for a shell started after sqgrasp was imported."""
    import sys

    if shell is None:
        ip = sys.modules.get("IPython")
        shell = ip.get_ipython() if ip is not None else None
    formatter = getattr(getattr(shell, "display_formatter", None), "mimebundle_formatter", None)
    if formatter is None:
        return False
    for module, name in _PLAN_TYPES:
        formatter.for_type_by_name(module, name, repr_mimebundle)
    return True


_attach_notebook_reprs()
