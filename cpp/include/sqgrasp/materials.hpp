/// \file materials.hpp
/// \brief GraspIt!'s seven materials and its static friction table (graspit-facts.md §2).
#pragma once

#include <string>

namespace sqgrasp {

enum class Material : int { Frictionless = 0, Glass, Metal, Plastic, Wood, Rubber, Stone };
constexpr int kNumMaterials = 7;

/// \brief Lower-case name ("metal", "rubber", ...).
const char* material_name(Material m);

/// \brief Parses a lower-case material name.
/// \throws std::invalid_argument naming the value and the allowed names.
Material material_from_name(const std::string& name);

/// \brief Static friction coefficient between two materials (symmetric; 0 with frictionless).
double static_friction(Material a, Material b);

}  // namespace sqgrasp
