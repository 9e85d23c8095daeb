#include "sqgrasp/hand_frame_features.hpp"

#include "sqgrasp/grasp_tester.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace sqgrasp {

Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> hand_frame_features(
    const Eigen::Matrix3Xd& cloud, const Eigen::Vector3d& center, double extent, const Eigen::Matrix3Xd& points,
    const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& rolls, const Eigen::VectorXd& spreads,
    const HandFrameGrid& grid) {
  const Eigen::Index n = points.cols(), k = cloud.cols();
  if (normals.cols() != n || rolls.size() != n || spreads.size() != n)
    throw std::invalid_argument(
        "hand_frame_features: points, normals, rolls and spreads must have one entry per grasp");
  if (k == 0) throw std::invalid_argument("hand_frame_features: the cloud is empty");
  if (grid.nx < 1 || grid.ny < 1 || grid.nz < 1 || !(grid.half_x > 0) || !(grid.half_y > 0) || !(grid.z_hi > grid.z_lo))
    throw std::invalid_argument("hand_frame_features: the grid is empty");
  const int cells = grid.cells();
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> out =
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>::Zero(n, grid.features());
  const double sx = grid.nx / (2.0 * grid.half_x), sy = grid.ny / (2.0 * grid.half_y);
  const double sz = grid.nz / (grid.z_hi - grid.z_lo);
  Eigen::Matrix3Xd local(3, k);
  for (Eigen::Index g = 0; g < n; ++g) {
    const Eigen::Isometry3d palm = palm_pose_on_surface(points.col(g), normals.col(g), rolls[g], 0.0);
    const Eigen::Matrix3d rt = palm.linear().transpose();  // object -> palm frame
    const Eigen::Vector3d origin = rt * points.col(g);
    double* row = out.data() + g * out.cols();
    double count = 0.0, mx = 0.0, my = 0.0, mz = 0.0, sxx = 0.0, syy = 0.0, sxy = 0.0;
    double standoff = std::numeric_limits<double>::infinity();
    local.noalias() = rt * cloud;  // one matrix product per grasp, then one pass over the points
    local.colwise() -= origin;
    for (Eigen::Index j = 0; j < k; ++j) {
      const auto l = local.col(j);
      if (std::abs(l.x()) < grid.palm_half && std::abs(l.y()) < grid.palm_half) standoff = std::min(standoff, l.z());
      // a cell index is the floor of these; for values >= 0 truncation is the floor
      const double fx = (l.x() + grid.half_x) * sx, fy = (l.y() + grid.half_y) * sy, fz = (l.z() - grid.z_lo) * sz;
      if (!(fx >= 0 && fx < grid.nx && fy >= 0 && fy < grid.ny && fz >= 0 && fz < grid.nz)) continue;
      row[(static_cast<int>(fx) * grid.ny + static_cast<int>(fy)) * grid.nz + static_cast<int>(fz)] += 1.0;
      count += 1.0;
      mx += l.x();
      my += l.y();
      mz += l.z();
      sxx += l.x() * l.x();
      syy += l.y() * l.y();
      sxy += l.x() * l.y();
    }
    for (int c = 0; c < cells; ++c) row[c] /= static_cast<double>(k);
    const double c0 = count + 1e-9;  // an empty grid gives zeros, not NaN
    mx /= c0;
    my /= c0;
    mz /= c0;
    // the moments about the mean from the raw sums: the points inside number `count`
    const double vx = std::max(0.0, sxx / c0 - mx * mx * (count / c0));
    const double vy = std::max(0.0, syy / c0 - my * my * (count / c0));
    const double cxy = sxy / c0 - mx * my * (count / c0);
    const Eigen::Vector3d c = rt * center - origin;
    double* e = row + cells;
    e[0] = c.x();
    e[1] = c.y();
    e[2] = c.z();
    e[3] = std::hypot(c.x(), c.y());
    e[4] = std::cos(spreads[g]);
    e[5] = std::sin(spreads[g]);
    e[6] = extent;
    e[7] = mx;
    e[8] = my;
    e[9] = mz;
    e[10] = std::sqrt(vx);
    e[11] = std::sqrt(vy);
    e[12] = cxy / 1e3;
    e[13] = count / static_cast<double>(k);
    e[14] = std::isfinite(standoff) ? standoff : 0.0;
  }
  return out;
}

}  // namespace sqgrasp
