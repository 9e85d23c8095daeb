// The friction table against graspit-facts.md §2, cell by cell.
#include <gtest/gtest.h>

#include "sqgrasp/materials.hpp"

#include <stdexcept>
#include <string>

using namespace sqgrasp;

TEST(Materials, NamesRoundTrip) {
  const char* names[] = {"frictionless", "glass", "metal", "plastic", "wood", "rubber", "stone"};
  for (int i = 0; i < kNumMaterials; ++i) {
    EXPECT_STREQ(material_name(static_cast<Material>(i)), names[i]);
    EXPECT_EQ(material_from_name(names[i]), static_cast<Material>(i));
  }
}

TEST(Materials, UnknownNameIsNamed) {
  try {
    material_from_name("steel");
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("\"steel\""), std::string::npos) << m;
    EXPECT_NE(m.find("\"rubber\""), std::string::npos) << m;
  }
  EXPECT_THROW(material_from_name("Metal"), std::invalid_argument);  // lower case only
}

TEST(Materials, StaticTableMatchesFacts) {
  // Upper triangle of facts §2 (glass, metal, plastic, wood, rubber, stone), typed in again here.
  const double upper[6][6] = {{0.2, 0.2, 0.2, 0.3, 1.0, 0.3}, {0, 0.2, 0.2, 0.3, 1.0, 0.4}, {0, 0, 0.3, 0.4, 1.0, 0.4},
                              {0, 0, 0, 0.4, 1.0, 0.6},       {0, 0, 0, 0, 2.0, 1.5},       {0, 0, 0, 0, 0, 0.7}};
  for (int i = 0; i < 6; ++i) {
    for (int j = i; j < 6; ++j) {
      const Material a = static_cast<Material>(i + 1), b = static_cast<Material>(j + 1);
      EXPECT_DOUBLE_EQ(static_friction(a, b), upper[i][j]) << material_name(a) << "-" << material_name(b);
      EXPECT_DOUBLE_EQ(static_friction(b, a), upper[i][j]) << "not symmetric";
    }
  }
  for (int i = 0; i < kNumMaterials; ++i) {
    EXPECT_EQ(static_friction(Material::Frictionless, static_cast<Material>(i)), 0.0);
    EXPECT_EQ(static_friction(static_cast<Material>(i), Material::Frictionless), 0.0);
  }
  // The pairs the paper's set-up uses.
  EXPECT_DOUBLE_EQ(static_friction(Material::Plastic, Material::Metal), 0.2);
  EXPECT_DOUBLE_EQ(static_friction(Material::Rubber, Material::Metal), 1.0);
}
