/// \file primitives.hpp
/// \brief Closed, outward, convex triangle meshes of simple solids (boxes, prisms, cylinders), the
/// building blocks of hand geometry. Each one is a single convex piece, so a link made of them can
/// be queried with exact convex distance algorithms part by part.
#pragma once

#include "sqgrasp/mesh.hpp"

#include <Eigen/Core>

#include <vector>

namespace sqgrasp {

/// A convex polygon in a plane, as (u, v) points.
using Polygon2 = std::vector<Eigen::Vector2d>;

/// \brief The axis-aligned box [lo, hi] (12 triangles).
/// \throws std::invalid_argument unless lo < hi in every coordinate and both are finite.
TriangleMesh box_mesh(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

/// \brief A convex polygon extruded along link axis `axis` (0 = x, 1 = y, 2 = z) from `lo` to `hi`.
/// The polygon's (u, v) are the two other axes in cyclic order: (y, z) for x, (z, x) for y, (x, y)
/// for z, so that u x v = the extrusion axis. Either winding is accepted; collinear and repeated
/// points are dropped.
/// \throws std::invalid_argument when the polygon has fewer than 3 distinct corners, is not convex,
/// has zero area, or lo >= hi.
TriangleMesh prism_mesh(int axis, const Polygon2& polygon, double lo, double hi);

/// \brief The regular `segments`-gon inscribed in the circle (center, radius), counter-clockwise,
/// its first corner at angle 0 (so with segments divisible by 4 the corners reach the full radius
/// along both axes).
/// \throws std::invalid_argument unless radius > 0 and 3 <= segments <= 1024.
Polygon2 regular_polygon(const Eigen::Vector2d& center, double radius, int segments);

/// \brief Clips a convex polygon to u in [umin, umax] and v in [vmin, vmax] (use +-infinity for an
/// open side). The result is convex; it may be empty.
Polygon2 clip_polygon(const Polygon2& polygon, double umin, double umax, double vmin, double vmax);

/// \brief Counter-clockwise convex polygon with collinear and repeated corners removed, or empty
/// when the input is not convex or has no area.
Polygon2 convex_ccw(const Polygon2& polygon);

/// \brief All meshes in one (vertices and faces appended; nothing is merged).
TriangleMesh concatenate(const std::vector<TriangleMesh>& meshes);

/// \brief True when every vertex lies on the inner side of (or within `tol` mm of) every face's
/// plane: the test the convex distance queries rely on.
bool is_convex(const TriangleMesh& mesh, double tol = 1e-9);

/// \brief The same mesh with every vertex mapped through `pose`.
TriangleMesh transformed(const TriangleMesh& mesh, const Eigen::Isometry3d& pose);

}  // namespace sqgrasp
