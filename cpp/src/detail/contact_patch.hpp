// From raw close feature pairs between one hand body and the object to GraspIt!'s contact set:
// duplicates within the merge radius dropped (the smaller gap kept), then points grouped by normal
// and each group reduced to the corners of its 2-D convex hull (graspit-facts.md §3.2).
#pragma once

#include <Eigen/Core>

#include <vector>

namespace sqgrasp::detail {

struct RawContact {
  Eigen::Vector3d on_object, on_hand;
  double gap;
  Eigen::Vector3d face_normal;  // outward normal of the object face (fallback when gap ~ 0)
};

struct PatchContact {
  Eigen::Vector3d position, normal;  // on the object; normal into the object
  double gap;
};

std::vector<PatchContact> reduce_contacts(std::vector<RawContact> raw, double merge_distance);

}  // namespace sqgrasp::detail
