// Any triangle mesh as a surface: prepare_surface against the closed mesh it was broken from, the
// winding tree against the brute-force sum, and the refusals.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "detail/winding_tree.hpp"
#include "sqgrasp/grasp_object.hpp"
#include "sqgrasp/mesh.hpp"
#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;

namespace {
TriangleMesh sphere() { return Superquadric(1.0, 1.0).mesh(20); }

// Every face its own three vertices, faces shuffled: what an STL file holds.
TriangleMesh soup(const TriangleMesh& m, unsigned seed) {
  std::vector<int> order(m.faces.rows());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::shuffle(order.begin(), order.end(), std::mt19937(seed));
  TriangleMesh s;
  s.vertices.resize(3 * m.faces.rows(), 3);
  s.faces.resize(m.faces.rows(), 3);
  for (Eigen::Index i = 0; i < m.faces.rows(); ++i)
    for (int k = 0; k < 3; ++k) {
      s.vertices.row(3 * i + k) = m.vertices.row(m.faces(order[i], k));
      s.faces(i, k) = static_cast<int>(3 * i + k);
    }
  return s;
}

// The faces whose centroid lies below `z`: a sphere with its cap cut off.
TriangleMesh cut_below(const TriangleMesh& m, double z) {
  TriangleMesh out{m.vertices, Faces()};
  std::vector<Eigen::Index> keep;
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    double c = 0;
    for (int k = 0; k < 3; ++k) c += m.vertices(m.faces(f, k), 2) / 3.0;
    if (c < z) keep.push_back(f);
  }
  out.faces.resize(static_cast<Eigen::Index>(keep.size()), 3);
  for (size_t i = 0; i < keep.size(); ++i) out.faces.row(static_cast<Eigen::Index>(i)) = m.faces.row(keep[i]);
  return out;
}
}  // namespace

TEST(SurfacePrep, ClosedOutwardMeshComesBackUnchanged) {
  const TriangleMesh m = sphere();
  SurfaceRepairs r;
  const TriangleMesh p = prepare_surface(m, -1.0, &r);
  EXPECT_TRUE(p.vertices == m.vertices);
  EXPECT_TRUE(p.faces == m.faces);
  EXPECT_EQ(r.merged_vertices + r.dropped_faces + r.flipped_faces + r.unreferenced_vertices, 0);
}

TEST(SurfacePrep, SoupBecomesTheClosedMeshAgain) {
  const TriangleMesh m = sphere();
  const TriangleMesh s = soup(m, 3);
  const MeshReport before = check_mesh(s);
  EXPECT_FALSE(before.ok());
  EXPECT_EQ(before.components, static_cast<int>(m.faces.rows()));
  EXPECT_EQ(before.boundary_edges, 3 * static_cast<int>(m.faces.rows()));
  SurfaceRepairs r;
  const TriangleMesh p = prepare_surface(s, -1.0, &r);
  const MeshReport after = check_mesh(p);
  EXPECT_TRUE(after.ok()) << after.problem();
  EXPECT_EQ(after.components, 1);
  EXPECT_EQ(p.vertices.rows(), m.vertices.rows());
  EXPECT_EQ(r.merged_vertices, s.vertices.rows() - m.vertices.rows());
  EXPECT_NEAR(signed_volume(p), signed_volume(m), 1e-9 * signed_volume(m));
}

TEST(SurfacePrep, FlippedFacesAndInsideOutPiecesTurnOutward) {
  TriangleMesh m = sphere();
  for (Eigen::Index f = 0; f < m.faces.rows(); f += 3) std::swap(m.faces(f, 1), m.faces(f, 2));
  EXPECT_FALSE(check_mesh(m).consistently_oriented);
  const TriangleMesh p = prepare_surface(m);
  EXPECT_TRUE(check_mesh(p).ok());
  TriangleMesh inside_out = sphere();
  inside_out.faces.col(1).swap(inside_out.faces.col(2));
  const TriangleMesh q = prepare_surface(inside_out);
  EXPECT_TRUE(check_mesh(q).ok());
  EXPECT_GT(signed_volume(q), 0.0);
}

TEST(SurfacePrep, OpenMeshKeepsItsRimAndFacesOutward) {
  const TriangleMesh open = cut_below(sphere(), 60.0);
  TriangleMesh flipped = open;
  flipped.faces.col(1).swap(flipped.faces.col(2));
  SurfaceRepairs r;
  const TriangleMesh p = prepare_surface(flipped, -1.0, &r);
  const MeshReport rep = check_mesh(p);
  EXPECT_FALSE(rep.closed);
  EXPECT_TRUE(rep.consistently_oriented);
  EXPECT_GT(rep.boundary_edges, 0);
  EXPECT_EQ(rep.components, 1);
  EXPECT_GT(r.unreferenced_vertices, 0);  // the cap's vertices
  EXPECT_EQ(r.flipped_faces, static_cast<int>(p.faces.rows()));
  // outward: the face normals point away from the sphere's centre
  for (Eigen::Index f = 0; f < p.faces.rows(); ++f) {
    const Eigen::Vector3d a = p.vertices.row(p.faces(f, 0)), b = p.vertices.row(p.faces(f, 1)),
                          c = p.vertices.row(p.faces(f, 2));
    ASSERT_GT((b - a).cross(c - a).dot(a + b + c), 0.0) << f;
  }
}

TEST(SurfacePrep, RefusesWhatCannotBeASurface) {
  TriangleMesh none;
  EXPECT_THROW(prepare_surface(none), std::invalid_argument);
  TriangleMesh flat = sphere();
  flat.vertices.col(2).setZero();
  flat.vertices.col(1).setZero();  // every face on a line: zero area
  try {
    prepare_surface(flat);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate"), std::string::npos) << e.what();
  }
  TriangleMesh nan = sphere();
  nan.vertices(3, 1) = std::nan("");
  EXPECT_THROW(prepare_surface(nan), std::invalid_argument);
  EXPECT_THROW(GraspObject(flat, Material::Metal), std::invalid_argument);
}

TEST(SurfacePrep, VolumeCentroidOfAnOffsetCone) {
  // A tetrahedron's centroid is its vertices' mean, wherever it is.
  TriangleMesh t;
  t.vertices.resize(4, 3);
  t.vertices << 1000, 2000, 3000, 1010, 2000, 3000, 1000, 2010, 3000, 1000, 2000, 3010;
  t.faces.resize(4, 3);
  t.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  ASSERT_TRUE(check_mesh(t).ok()) << check_mesh(t).problem();
  const Eigen::Vector3d expect = t.vertices.colwise().mean();
  EXPECT_LT((volume_centroid(t) - expect).norm(), 1e-9);
}

TEST(WindingTree, EqualsTheBruteForceSumOnClosedAndOpenMeshes) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-120.0, 120.0);
  for (const TriangleMesh& m : {sphere(), cut_below(sphere(), 60.0), soup(cut_below(sphere(), 0.0), 5)}) {
    const detail::WindingTree tree(m);
    for (int i = 0; i < 400; ++i) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng));
      ASSERT_NEAR(tree.winding_number(p), winding_number(m.vertices, m.faces, p), 1e-9) << p.transpose();
    }
    // points just off the surface, where the clusters' boxes contain the point
    for (Eigen::Index v = 0; v < m.vertices.rows(); v += 7) {
      const Eigen::Vector3d p = 1.001 * Eigen::Vector3d(m.vertices.row(v));
      ASSERT_NEAR(tree.winding_number(p), winding_number(m.vertices, m.faces, p), 1e-9);
    }
  }
  const TriangleMesh open = cut_below(sphere(), 60.0);
  const GraspObject obj(open, Material::Metal);
  EXPECT_FALSE(obj.solid());
  EXPECT_TRUE(obj.contains(Eigen::Vector3d(0, 0, 0)));     // inside a sphere missing its cap
  EXPECT_FALSE(obj.contains(Eigen::Vector3d(0, 0, 200)));  // outside
  EXPECT_FALSE(obj.contains(Eigen::Vector3d(150, 0, 0)));
}

TEST(SurfacePrep, AnObjectFromAPreparedSurfaceIsTheObjectBuiltFromTheRawMesh) {
  TriangleMesh raw = cut_below(sphere(), 60.0);
  raw.faces.col(1).swap(raw.faces.col(2));
  const GraspObject direct(raw, Material::Metal);
  PreparedSurface s;
  s.input_report = check_mesh(raw);
  s.mesh = prepare_surface(raw, -1.0, &s.repairs);
  s.solid = check_mesh(s.mesh).ok();
  const GraspObject prepared(s, Material::Metal, direct.center(), direct.max_radius());
  EXPECT_TRUE(prepared.mesh().vertices == direct.mesh().vertices);
  EXPECT_TRUE(prepared.mesh().faces == direct.mesh().faces);
  EXPECT_TRUE(prepared.face_normals() == direct.face_normals());
  EXPECT_EQ(prepared.solid(), direct.solid());
  EXPECT_EQ(prepared.repairs().flipped_faces, direct.repairs().flipped_faces);
  EXPECT_EQ(prepared.input_report().boundary_edges, direct.input_report().boundary_edges);
  PreparedSurface bad = s;
  bad.mesh.faces(0, 0) = static_cast<int>(bad.mesh.vertices.rows());
  EXPECT_THROW(GraspObject(bad, Material::Metal, direct.center(), 1.0), std::invalid_argument);
}
