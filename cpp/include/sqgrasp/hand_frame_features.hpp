/// \file hand_frame_features.hpp
/// \brief What the hand would see of an object at a candidate grasp: the object's surface points in the
/// palm's frame of the grasp, summarised as an occupancy grid and a few moments (layout
/// sqgrasp.handframe.v1, the geometry prior's features). Why in C++: a plan ranks thousands of candidates
/// against hundreds of points each, one pass over the points per candidate.
#pragma once

#include <Eigen/Core>

namespace sqgrasp {

/// The grid in the palm frame (palm_pose_on_surface at the grasp, standoff 0): cells of x in
/// [-half_x, half_x), y in [-half_y, half_y), z (the approach, into the object) in [z_lo, z_hi); and the
/// palm's footprint (|x|, |y| < palm_half) the standoff is measured in.
struct HandFrameGrid {
  int nx = 4, ny = 8, nz = 6;
  double half_x = 110.0, half_y = 110.0, z_lo = -50.0, z_hi = 190.0, palm_half = 45.0;
  int cells() const { return nx * ny * nz; }
  int features() const { return cells() + 15; }
};

/// \brief One row per grasp (points, normals: 3 x N, mm and unit; rolls, spreads: N, rad) of the object
/// whose surface is `cloud` (3 x K, mm), centre `center` and largest extent `extent` (mm). Columns: the
/// share of the K points in each cell (index (ix * ny + iy) * nz + iz); then the centre in the palm frame
/// (3) and its distance from the approach axis; cos and sin of the spread; the extent; the mean (3) and
/// standard deviations in x and y of the points inside the grid, their x-y covariance / 1000, their share;
/// the standoff (the smallest z of a point in the palm's footprint, anywhere along z; 0 when none).
/// \throws std::invalid_argument when the sizes disagree, the cloud is empty or the grid is empty.
Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> hand_frame_features(
    const Eigen::Matrix3Xd& cloud, const Eigen::Vector3d& center, double extent, const Eigen::Matrix3Xd& points,
    const Eigen::Matrix3Xd& normals, const Eigen::VectorXd& rolls, const Eigen::VectorXd& spreads,
    const HandFrameGrid& grid = HandFrameGrid());

}  // namespace sqgrasp
