// The contact search between one hand link and the object: GraspIt!'s 15 feature tests per close
// triangle pair (each of the 3 hand vertices against the object triangle, each of the 3 object vertices
// against the hand triangle, the 9 edge pairs), every pair closer than the threshold kept as a raw
// contact. detail/contact_patch.hpp then merges and reduces them to patch corners.
#pragma once

#include <Eigen/Geometry>

#include <vector>

#include "detail/contact_patch.hpp"
#include "detail/distance_backend.hpp"
#include "sqgrasp/grasp_object.hpp"

namespace sqgrasp::detail {

struct LinkGeometry;

/// Appends to `raw` every feature pair closer than `threshold` between the triangles of link `g` at
/// `pose` and the object faces in `candidates` (faces in the given order, then the link's triangles in
/// order). A triangle is tested against a face only if their boxes, the face's grown by the threshold,
/// meet, and, with a part mask, only if its part is in the face's mask; with skip_apart a triangle pair
/// lying beyond the threshold (plus kSkipMargin) on one side of either's plane is skipped, which loses
/// nothing (every point of one is then farther than the threshold from the other).
void find_feature_pairs(const LinkGeometry& g, const Eigen::Isometry3d& pose, const GraspObject& object,
                        const ContactCandidates& candidates, double threshold, std::vector<RawContact>& raw);

}  // namespace sqgrasp::detail
