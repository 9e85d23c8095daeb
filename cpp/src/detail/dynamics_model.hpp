// The prepared, read-only part of a DynamicValidator: Bullet-ready bodies of the object and of each
// hand link, which links move, and the joint that moves them. Each validation builds its own Bullet
// world from this (one world per grasp: deterministic on any thread count).
#pragma once

#include "detail/bullet_world.hpp"

#include <vector>

namespace sqgrasp::detail {

struct DynamicsModel {
  PreparedBody object;
  std::vector<PreparedBody> links;         // per hand link, palm first
  std::vector<char> moving;                // per link: on a hinge or slider, driven closed (else fixed to the palm)
  std::vector<std::vector<int>> linkages;  // links whose joints one closing DOF drives in several chains
  std::vector<int> parent;                 // per link: the link its joint hangs from (-1 for the palm)
  std::vector<double> close_sign;          // per link: +1/-1, the joint's closing direction about its +z
  std::vector<double> friction;            // per link, against the object (already times friction_scale)
};

}  // namespace sqgrasp::detail
