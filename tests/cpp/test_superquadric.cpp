// Superquadric geometry against analytic facts and GraspIt!'s own copy of the paper mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>
#include <vector>

#include "sqgrasp/superquadric.hpp"

using namespace sqgrasp;

namespace {
constexpr double kPi = 3.14159265358979323846;
const std::vector<std::pair<double, double>> kShapes = {{0.3, 0.3}, {0.3, 1.0}, {1.0, 0.3}, {1.0, 1.0}, {1.7, 1.7},
                                                        {0.3, 1.7}, {1.7, 0.3}, {1.0, 0.2}, {2.0, 2.0}, {0.1, 0.5}};

Superquadric shape(double e1, double e2) { return Superquadric(e1, e2, Eigen::Vector3d(1.0, 0.8, 1.3), 180.0); }
}  // namespace

TEST(Superquadric, SurfacePointsSatisfyInsideOutside) {
  for (auto [e1, e2] : kShapes) {
    const Superquadric s = shape(e1, e2);
    for (int i = 0; i <= 40; ++i) {
      for (int j = 0; j <= 80; ++j) {
        const double eta = -kPi / 2 + kPi * i / 40, omega = -kPi + 2 * kPi * j / 80;
        const Eigen::Vector3d p = s.surface_point(eta, omega);
        // Points at the poles/axes have F computed from exact zeros; elsewhere F = 1 to rounding.
        EXPECT_NEAR(s.inside_outside(p), 1.0, 1e-9) << e1 << " " << e2 << " " << eta << " " << omega;
      }
    }
  }
}

TEST(Superquadric, NormalsAreUnitAndOrthogonalToTangents) {
  for (auto [e1, e2] : kShapes) {
    if (e1 >= 2.0 || e2 >= 2.0) continue;  // e = 2 has sharp edges: normals are not smooth there
    const Superquadric s = shape(e1, e2);
    const double h = 1e-6;
    for (int i = 1; i < 20; ++i) {
      for (int j = 0; j < 40; ++j) {
        const double eta = -kPi / 2 + kPi * i / 20 + 0.013, omega = -kPi + 2 * kPi * j / 40 + 0.021;
        const Eigen::Vector3d n = s.normal(eta, omega);
        EXPECT_NEAR(n.norm(), 1.0, 1e-12);
        const Eigen::Vector3d te = (s.surface_point(eta + h, omega) - s.surface_point(eta - h, omega)) / (2 * h);
        const Eigen::Vector3d tw = (s.surface_point(eta, omega + h) - s.surface_point(eta, omega - h)) / (2 * h);
        if (te.norm() > 1e-3) EXPECT_NEAR(n.dot(te.normalized()), 0.0, 1e-5) << e1 << " " << e2;
        if (tw.norm() > 1e-3) EXPECT_NEAR(n.dot(tw.normalized()), 0.0, 1e-5) << e1 << " " << e2;
        // Outward: a small step along n leaves the solid.
        EXPECT_GT(s.inside_outside(s.surface_point(eta, omega) + 1e-3 * n), 1.0);
      }
    }
  }
}

TEST(Superquadric, RayPointLandsOnTheSurfaceAlongTheRay) {
  for (auto [e1, e2] : kShapes) {
    const Superquadric s = shape(e1, e2);
    for (int k = 0; k < 200; ++k) {
      const Eigen::Vector3d u(std::sin(0.7 * k + 0.1), std::cos(1.3 * k), std::sin(0.37 * k - 0.2));
      const Eigen::Vector3d p = s.ray_point(3.0 * u);
      EXPECT_NEAR(s.inside_outside(p), 1.0, 1e-9);
      EXPECT_NEAR(p.normalized().dot(u.normalized()), 1.0, 1e-12);
    }
  }
  EXPECT_THROW(shape(1.0, 1.0).ray_point(Eigen::Vector3d::Zero()), std::invalid_argument);
}

TEST(Superquadric, SphereIsTheNinetyMillimetreSphere) {
  const Superquadric s(1.0, 1.0);
  for (int k = 0; k < 100; ++k) {
    const double eta = -1.5 + 0.03 * k, omega = -3.1 + 0.062 * k;
    const Eigen::Vector3d p = s.surface_point(eta, omega);
    EXPECT_NEAR(p.norm(), 90.0, 1e-9);
    EXPECT_NEAR(s.normal(eta, omega).dot(p / 90.0), 1.0, 1e-12);
  }
}

TEST(Superquadric, PaperMeshIsClosedOutwardAndSized) {
  for (auto [e1, e2] : kShapes) {
    const Superquadric s = shape(e1, e2);
    const TriangleMesh m = s.mesh(25);
    EXPECT_EQ(m.vertices.rows(), 554);
    EXPECT_EQ(m.faces.rows(), 1104);
    const MeshReport r = check_mesh(m);
    EXPECT_TRUE(r.ok()) << r.problem();
    EXPECT_EQ(r.euler_characteristic, 2);
    EXPECT_GT(r.signed_volume, 0.0);
    const Eigen::Vector3d ext = m.vertices.colwise().maxCoeff() - m.vertices.colwise().minCoeff();
    EXPECT_NEAR(ext.maxCoeff(), 180.0, 1e-9);
    for (Eigen::Index i = 0; i < m.vertices.rows(); ++i)
      EXPECT_NEAR(s.inside_outside(m.vertices.row(i).transpose()), 1.0, 1e-9);
  }
}

TEST(Superquadric, OtherResolutionsStayClosed) {
  for (int n : {4, 5, 7, 50}) {
    const TriangleMesh m = Superquadric(0.6, 1.4).mesh(n);
    EXPECT_EQ(m.vertices.rows(), 2 + (n - 2) * (n - 1));
    const MeshReport r = check_mesh(m);
    EXPECT_TRUE(r.ok()) << n << ": " << r.problem();
    EXPECT_EQ(r.euler_characteristic, 2);
  }
}

TEST(Superquadric, MeshEqualsGraspItsCopyOfThePaperMesh) {
  // The oracle's .off files are the meshes GraspIt! loaded (same grid, merged poles and seam).
  for (const char* name : {"se_e1_1.0_e2_1.0", "se_e1_1.0_e2_0.3"}) {
    std::ifstream in(std::string(SQGRASP_ORACLE_DIR) + "/" + name + ".off");
    ASSERT_TRUE(in.good()) << name;
    std::string magic;
    int nv, nf, ne;
    in >> magic >> nv >> nf >> ne;
    const double e2 = std::string(name).find("0.3") != std::string::npos ? 0.3 : 1.0;
    const TriangleMesh m = Superquadric(1.0, e2).mesh(25);
    ASSERT_EQ(nv, m.vertices.rows());
    ASSERT_EQ(nf, m.faces.rows());
    for (int i = 0; i < nv; ++i) {
      double x, y, z;
      in >> x >> y >> z;
      EXPECT_NEAR(x, m.vertices(i, 0), 1e-6);
      EXPECT_NEAR(y, m.vertices(i, 1), 1e-6);
      EXPECT_NEAR(z, m.vertices(i, 2), 1e-6);
    }
    for (int f = 0; f < nf; ++f) {
      int k, a, b, c;
      in >> k >> a >> b >> c;
      EXPECT_EQ(a, m.faces(f, 0));
      EXPECT_EQ(b, m.faces(f, 1));
      EXPECT_EQ(c, m.faces(f, 2));
    }
  }
}

TEST(Superquadric, RejectsOutOfRangeParameters) {
  EXPECT_THROW(Superquadric(0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(Superquadric(2.1, 1.0), std::invalid_argument);
  EXPECT_THROW(Superquadric(1.0, std::nan("")), std::invalid_argument);
  EXPECT_THROW(Superquadric(1.0, 1.0, Eigen::Vector3d(1, -1, 1)), std::invalid_argument);
  EXPECT_THROW(Superquadric(1.0, 1.0, Eigen::Vector3d::Ones(), INFINITY), std::invalid_argument);
  EXPECT_THROW(Superquadric(1.0, 1.0).mesh(2), std::invalid_argument);
  EXPECT_THROW(Superquadric(1.0, 1.0).mesh(3), std::invalid_argument);
}

namespace {
Eigen::Isometry3d test_pose() {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, -2.0, 0.5).normalized()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(120.0, -35.0, 410.0);
  return pose;
}
}  // namespace

TEST(Superquadric, PosedQueriesAreWorldFrame) {
  const Eigen::Isometry3d pose = test_pose();
  for (auto [e1, e2] : kShapes) {
    const Superquadric flat = shape(e1, e2);
    const Superquadric posed = Superquadric::with_axes(e1, e2, flat.semi_axes(), pose);
    EXPECT_TRUE(posed.posed());
    EXPECT_FALSE(flat.posed());
    for (int i = 0; i <= 12; ++i) {
      for (int j = 0; j <= 16; ++j) {
        const double eta = -kPi / 2 + kPi * i / 12, omega = -kPi + 2 * kPi * j / 16;
        const Eigen::Vector3d p0 = flat.surface_point(eta, omega), p1 = posed.surface_point(eta, omega);
        EXPECT_LT((p1 - pose * p0).norm(), 1e-10);
        EXPECT_LT((posed.normal(eta, omega) - pose.linear() * flat.normal(eta, omega)).norm(), 1e-12);
        EXPECT_NEAR(posed.inside_outside(p1), 1.0, 1e-9);
        EXPECT_GT(posed.inside_outside(p1 + 2.0 * posed.normal(eta, omega)), 1.0);
      }
    }
    EXPECT_EQ(posed.inside_outside(pose.translation()), 0.0);
    const Eigen::Vector3d u(0.3, -0.8, 0.4);
    EXPECT_LT((posed.ray_point(pose.linear() * u) - pose * flat.ray_point(u)).norm(), 1e-9);
    const TriangleMesh m0 = flat.mesh(25), m1 = posed.mesh(25);
    EXPECT_EQ(m0.faces, m1.faces);
    for (Eigen::Index v = 0; v < m0.vertices.rows(); ++v) {
      EXPECT_LT((Eigen::Vector3d(m1.vertices.row(v)) - pose * Eigen::Vector3d(m0.vertices.row(v))).norm(), 1e-9);
    }
    EXPECT_TRUE(check_mesh(m1).ok());
  }
}

TEST(Superquadric, AxesFormEqualsExtentFormBitForBit) {
  for (auto [e1, e2] : kShapes) {
    const Superquadric ext = shape(e1, e2);
    const Superquadric ax = Superquadric::with_axes(e1, e2, ext.semi_axes());
    EXPECT_FALSE(ax.posed());
    EXPECT_EQ(ax.semi_axes(), ext.semi_axes());
    EXPECT_EQ(ax.extent(), ext.extent());
    EXPECT_EQ(ax.mesh(25).vertices, ext.mesh(25).vertices);
    EXPECT_EQ(ax.normal(0.3, 1.1), ext.normal(0.3, 1.1));
    EXPECT_EQ(ax.inside_outside(Eigen::Vector3d(10, 20, 30)), ext.inside_outside(Eigen::Vector3d(10, 20, 30)));
  }
  EXPECT_EQ(Superquadric::with_axes(1.0, 0.3, Eigen::Vector3d::Constant(90.0)).mesh(25).vertices,
            Superquadric(1.0, 0.3).mesh(25).vertices);
}

TEST(Superquadric, BadAxesAndPosesAreRefusedByName) {
  EXPECT_THROW(Superquadric::with_axes(1.0, 1.0, Eigen::Vector3d(1.0, -1.0, 1.0)), std::invalid_argument);
  Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
  scaled.linear() *= 2.0;
  try {
    Superquadric::with_axes(1.0, 1.0, Eigen::Vector3d::Ones(), scaled);
    FAIL() << "a scaling pose was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("pose must be a rigid 4x4 transform"), std::string::npos) << e.what();
  }
  Eigen::Matrix4d reflect = Eigen::Matrix4d::Identity();
  reflect(0, 0) = -1.0;
  EXPECT_THROW(require_rigid(reflect), std::invalid_argument);
  try {
    Superquadric::with_axes(1.0, 1.0, Eigen::Vector3d(1.0, 0.0, 1.0));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("semi_axes[1] = 0"), std::string::npos) << e.what();
  }
}

TEST(Superquadric, TaperingScalesTheCrossSectionsAlongZ) {
  const Superquadric plain = Superquadric::with_axes(0.7, 1.2, {30, 20, 50});
  const Superquadric tapered = plain.deformed({0.6, -0.4, 0.0, 0.0});
  EXPECT_TRUE(tapered.is_deformed());
  for (int i = 0; i <= 10; ++i) {
    for (int j = 0; j < 16; ++j) {
      const double eta = -kPi / 2 + kPi * i / 10, omega = -kPi + 2 * kPi * j / 16;
      const Eigen::Vector3d p = plain.surface_point(eta, omega), q = tapered.surface_point(eta, omega);
      EXPECT_NEAR(q[0], (1.0 + 0.6 * p[2] / 50.0) * p[0], 1e-12);
      EXPECT_NEAR(q[1], (1.0 - 0.4 * p[2] / 50.0) * p[1], 1e-12);
      EXPECT_EQ(q[2], p[2]);
      EXPECT_NEAR(tapered.inside_outside(q), 1.0, 1e-9);
    }
  }
}

TEST(Superquadric, BendingPutsTheAxisOnACircle) {
  const double k = 0.01, alpha = 2.2;
  const Superquadric plain = Superquadric::with_axes(0.5, 0.8, {20, 15, 90});
  const Superquadric bent = plain.deformed({0.0, 0.0, k, alpha});
  const Eigen::Vector3d d(std::cos(alpha), std::sin(alpha), 0.0), side(-std::sin(alpha), std::cos(alpha), 0.0);
  const Eigen::Vector3d centre = d / k;  // the centre of curvature
  for (int i = 0; i <= 12; ++i) {
    for (int j = 0; j < 16; ++j) {
      const double eta = -kPi / 2 + kPi * i / 12, omega = -kPi + 2 * kPi * j / 16;
      const Eigen::Vector3d p = plain.surface_point(eta, omega), q = bent.surface_point(eta, omega) - centre;
      // Offset r from the axis toward alpha: at 1/k - r from the centre, at the angle k z about it.
      EXPECT_NEAR(std::hypot(q.dot(d), q[2]), 1.0 / k - p.dot(d), 1e-9);
      EXPECT_NEAR(std::atan2(q[2], -q.dot(d)), k * p[2], 1e-12);
      EXPECT_NEAR(q.dot(side), p.dot(side), 1e-9);
      EXPECT_NEAR(bent.inside_outside(q + centre), 1.0, 1e-9);
    }
  }
}

TEST(Superquadric, DeformedNormalsAreOutwardAndOrthogonalToTangents) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  pose.translation() = Eigen::Vector3d(5, -20, 40);
  const Superquadric s = Superquadric::with_axes(0.6, 1.3, {35, 25, 70}, pose).deformed({-0.3, 0.8, 0.008, 0.4});
  const double h = 1e-6;
  for (int i = 1; i < 20; ++i) {
    for (int j = 0; j < 30; ++j) {
      const double eta = -kPi / 2 + kPi * i / 20 + 0.01, omega = -kPi + 2 * kPi * j / 30 + 0.02;
      const Eigen::Vector3d p = s.surface_point(eta, omega), n = s.normal(eta, omega);
      EXPECT_NEAR(n.norm(), 1.0, 1e-12);
      const Eigen::Vector3d te = s.surface_point(eta + h, omega) - s.surface_point(eta - h, omega);
      const Eigen::Vector3d tw = s.surface_point(eta, omega + h) - s.surface_point(eta, omega - h);
      EXPECT_NEAR(n.dot(te.normalized()), 0.0, 1e-5);
      EXPECT_NEAR(n.dot(tw.normalized()), 0.0, 1e-5);
      EXPECT_GT(s.inside_outside(p + 0.5 * n), 1.0);
      EXPECT_LT(s.inside_outside(p - 0.5 * n), 1.0);
      EXPECT_LT((s.project(p + 0.3 * n) - p).norm(), 2.0);  // back onto the surface, near p
      EXPECT_NEAR(s.inside_outside(s.project(p + 0.3 * n)), 1.0, 1e-9);
    }
  }
  EXPECT_TRUE(check_mesh(s.mesh(40)).ok());
}

TEST(Superquadric, NoDeformationIsBitForBitUndeformed) {
  const Superquadric plain = shape(0.3, 1.7);
  const Superquadric zero = plain.deformed({0.0, -0.0, 0.0, 1.0});
  EXPECT_FALSE(zero.is_deformed());
  EXPECT_EQ(zero.mesh(25).vertices, plain.mesh(25).vertices);
  EXPECT_EQ(zero.normal(0.4, -1.0), plain.normal(0.4, -1.0));
  EXPECT_EQ(zero.ray_point(Eigen::Vector3d(1, 2, 3)), plain.ray_point(Eigen::Vector3d(1, 2, 3)));
}

TEST(Superquadric, BadDeformationsAreRefusedByName) {
  const Superquadric s = Superquadric::with_axes(1.0, 1.0, {30, 20, 40});
  auto message = [&](const Deformation& d) {
    try {
      s.deformed(d);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(message({1.5, 0, 0, 0}).find("taper kx = 1.5"), std::string::npos);
  EXPECT_NE(message({0, -1.1, 0, 0}).find("taper ky"), std::string::npos);
  EXPECT_NE(message({0, 0, -0.01, 0}).find("bend k = -0.01"), std::string::npos);
  EXPECT_NE(message({0, 0, 0.01, std::nan("")}).find("bend alpha"), std::string::npos);
  // Radius 20 mm inside the 30 mm half-width toward alpha = 0; along y (alpha = pi/2) 20 mm is the limit.
  EXPECT_NE(message({0, 0, 0.05, 0}).find("too large"), std::string::npos);
  EXPECT_NE(message({0, 0, 0.05, kPi / 2}).find("too large"), std::string::npos);
  EXPECT_EQ(message({0, 0, 0.049, kPi / 2}), "accepted");
  try {
    Superquadric::with_axes(1.0, 1.0, {3, 3, 4000}).deformed({0, 0, 0.001, 0});  // k a3 = 4 > pi
    FAIL() << "a bend whose ends meet was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("the bent ends must not meet"), std::string::npos) << e.what();
  }
  EXPECT_THROW(s.deformed({0, 0, 0.01, 0}).ray_point(Eigen::Vector3d(1, 0, 0)), std::invalid_argument);
}
