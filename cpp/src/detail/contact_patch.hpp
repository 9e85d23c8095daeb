// From raw close feature pairs between one hand link and the object to GraspIt!'s contact set:
// duplicates within the merge radius dropped (the smaller gap kept), then points grouped by normal
// and each group reduced to the corners of its 2-D convex hull (graspit-facts.md §3.2). And the other
// way round, for the volume's cost bound: a contact set thinned patch by patch.
#pragma once

#include "sqgrasp/contact.hpp"

#include <Eigen/Core>

#include <vector>

namespace sqgrasp::detail {

struct RawContact {
  Eigen::Vector3d on_object, on_hand;
  double gap;
  Eigen::Vector3d face_normal;  // outward normal of the object face (fallback when gap ~ 0)
  int face = -1;                // the object face (-1: unknown); tells a flat region of several faces
};

struct PatchContact {
  Eigen::Vector3d position, normal;  // on the object; normal into the object
  double gap;
};

/// GraspIt!'s rule, exactly: a flat patch gives the corners of its 2-D hull. A round patch (a
/// polygonal cylinder cap under the palm) therefore gives every polygon corner along its rim that
/// survives the merge radius: 20-35 contacts for a 48-section cap of radius 40 mm.
std::vector<PatchContact> reduce_contacts(std::vector<RawContact> raw, double merge_distance);

/// Indices (increasing) of the contacts to keep so that at most `limit` remain, or all of them when
/// they already fit. Only flat patches are thinned: contacts of one hand link with the same mu and
/// normals within GraspIt!'s grouping tolerance (dot > 1 - 1e-3). The largest patch loses one point at
/// a time: first points inside its 2-D hull, then the hull corner whose triangle with its two
/// neighbours is smallest (the corner whose loss shrinks the patch least), down to a triangle; contacts
/// outside flat patches are never dropped, so more than `limit` may remain when the patches are small.
/// Deterministic (ties go to the lower index). For the volume only: the hull of a subset of wrenches
/// lies inside the hull of all of them, so the volume of the kept set is a lower bound.
std::vector<int> thin_patches(const Contacts& contacts, int limit);

}  // namespace sqgrasp::detail
