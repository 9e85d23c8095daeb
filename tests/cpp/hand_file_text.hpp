// Test helpers for hand files as text: read a file, edit one occurrence, and catch the error a text
// gives (shared by the hand, hand builder and hand joint units).
#pragma once

#include <gtest/gtest.h>

#include "sqgrasp/hand.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace sqgrasp_test {

inline std::string read(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The message HandModel::from_json_text throws for `text`, or "(no error)".
inline std::string error_of(const std::string& text) {
  try {
    sqgrasp::HandModel::from_json_text(text, "test.json");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

// Replaces the one occurrence of `from` in `text` (fails the test when it is not exactly one).
inline std::string with(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  EXPECT_EQ(text.find(from, at + 1), std::string::npos) << "ambiguous: " << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

}  // namespace sqgrasp_test
