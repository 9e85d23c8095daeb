/// \file contact.hpp
/// \brief A contact between a hand link and the grasped object, as the quality measures take it.
#pragma once

#include <Eigen/Core>

#include <vector>

namespace sqgrasp {

struct Contact {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< on the object, object frame, mm
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();   ///< unit, into the object (the push direction)
  double mu = 0.0;                                     ///< static friction coefficient
  int link = -1;                                       ///< hand link index (-1: not from a hand)
  double gap = 0.0;                                    ///< hand-object distance at this point, mm
};

using Contacts = std::vector<Contact>;

}  // namespace sqgrasp
