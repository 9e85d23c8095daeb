#include "sqgrasp/materials.hpp"

#include <stdexcept>

namespace sqgrasp {

namespace {
constexpr const char* kNames[kNumMaterials] = {"frictionless", "glass", "metal", "plastic", "wood", "rubber", "stone"};

// GraspIt!'s World static table (graspit-facts.md §2), rows and columns in Material order. Written
// out in full (not as the upper triangle) so that symmetry is a property a test can check.
constexpr double kStatic[kNumMaterials][kNumMaterials] = {
    //  frict glass metal plast wood  rubb  stone
    {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0},  // frictionless
    {0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.3},  // glass
    {0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.4},  // metal
    {0.0, 0.2, 0.2, 0.3, 0.4, 1.0, 0.4},  // plastic
    {0.0, 0.3, 0.3, 0.4, 0.4, 1.0, 0.6},  // wood
    {0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.5},  // rubber
    {0.0, 0.3, 0.4, 0.4, 0.6, 1.5, 0.7},  // stone
};

int index_of(Material m, const char* what) {
  const int i = static_cast<int>(m);
  if (i < 0 || i >= kNumMaterials)
    throw std::invalid_argument(std::string(what) + " = " + std::to_string(i) + " is not a material: allowed 0..6");
  return i;
}
}  // namespace

const char* material_name(Material m) { return kNames[index_of(m, "material")]; }

Material material_from_name(const std::string& name) {
  for (int i = 0; i < kNumMaterials; ++i)
    if (name == kNames[i]) return static_cast<Material>(i);
  std::string allowed;
  for (int i = 0; i < kNumMaterials; ++i) allowed += std::string(i ? ", " : "") + "\"" + kNames[i] + "\"";
  throw std::invalid_argument("material = \"" + name + "\" is unknown: allowed " + allowed);
}

double static_friction(Material a, Material b) { return kStatic[index_of(a, "a")][index_of(b, "b")]; }

}  // namespace sqgrasp
