// Where the shipped Barrett hand comes from (issue 23): the copy compiled into the library must be
// the shipped file byte for byte and give the same model bit for bit as reading that file; the
// SQGRASP_HANDS_DIR override wins when it holds a barrett.json, is skipped when it does not, and a bad
// override file is an error. scripts/install_check.sh checks the same from an installed, moved prefix.
#include <gtest/gtest.h>

#include "sqgrasp/hand.hpp"

#include "detail/embedded_hands.hpp"
#include "test_hand_same.hpp"

#include <cstdlib>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <sys/stat.h>
#include <unistd.h>

using namespace sqgrasp;
using sqgrasp_test::expect_same_hand;

namespace {
const std::string kShippedBarrett = std::string(SQGRASP_HANDS_DIR) + "/barrett.json";

std::string read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void write(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  ASSERT_TRUE(out) << path;
  out << text;
}

// Sets (or, with nullopt, unsets) SQGRASP_HANDS_DIR for one scope and restores what was there.
class ScopedHandsDir {
 public:
  explicit ScopedHandsDir(const std::optional<std::string>& value) {
    if (const char* old = std::getenv(HandModel::kHandsDirEnv)) old_ = old;
    if (value) {
      ::setenv(HandModel::kHandsDirEnv, value->c_str(), 1);
    } else {
      ::unsetenv(HandModel::kHandsDirEnv);
    }
  }
  ~ScopedHandsDir() {
    if (old_) {
      ::setenv(HandModel::kHandsDirEnv, old_->c_str(), 1);
    } else {
      ::unsetenv(HandModel::kHandsDirEnv);
    }
  }

 private:
  std::optional<std::string> old_;
};

// A fresh empty folder for one test.
std::string temp_dir() {
  std::string tmpl = ::testing::TempDir() + "sqgrasp-hands-XXXXXX";
  if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + tmpl);
  return tmpl;
}

}  // namespace

TEST(EmbeddedHand, TextIsTheShippedFileByteForByte) {
  const std::string_view embedded = detail::embedded_barrett_json();
  const std::string file = read(kShippedBarrett);
  ASSERT_FALSE(file.empty());
  EXPECT_EQ(embedded.size(), file.size());
  EXPECT_TRUE(embedded == file) << "rebuild: the embedded copy is older than " << kShippedBarrett;
}

TEST(EmbeddedHand, BarrettEqualsTheModelReadFromTheFile) {
  ScopedHandsDir env(std::nullopt);
  const HandModel embedded = HandModel::barrett();
  EXPECT_EQ(embedded.source(), HandModel::kEmbeddedBarrettSource);
  const HandModel file = HandModel::load(kShippedBarrett);
  EXPECT_EQ(file.source(), kShippedBarrett);
  expect_same_hand(embedded, file);
  // The same joint values give the same link poses, bit for bit.
  Eigen::VectorXd q(embedded.num_joints());
  for (int j = 0; j < q.size(); ++j) q[j] = 0.1 * (j + 1);
  std::vector<Eigen::Isometry3d> pa, pb;
  embedded.link_poses(Eigen::Isometry3d::Identity(), q, pa);
  file.link_poses(Eigen::Isometry3d::Identity(), q, pb);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t k = 0; k < pa.size(); ++k) EXPECT_TRUE(pa[k].matrix() == pb[k].matrix()) << k;
}

TEST(EmbeddedHand, BarrettNeedsNoFilesWhenTheOverrideIsAbsent) {
  const std::string empty_dir = temp_dir();
  for (const std::string& dir : {std::string("/nonexistent/sqgrasp-hands"), std::string(), empty_dir}) {
    ScopedHandsDir env(dir);
    const HandModel h = HandModel::barrett();
    EXPECT_EQ(h.source(), HandModel::kEmbeddedBarrettSource) << "SQGRASP_HANDS_DIR = \"" << dir << "\"";
    EXPECT_EQ(h.name(), "barrett");
    EXPECT_EQ(h.num_links(), 9);  // palm, 3 + 3 finger links, 2 thumb links
  }
  ::rmdir(empty_dir.c_str());
}

TEST(EmbeddedHand, OverrideFolderWins) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/barrett.json";
  std::string text = read(kShippedBarrett);
  const std::string from = "\"name\": \"barrett\"";
  const size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos);
  ASSERT_EQ(text.find(from, at + 1), std::string::npos);
  text.replace(at, from.size(), "\"name\": \"barrett-override\"");
  write(path, text);
  {
    ScopedHandsDir env(dir);
    const HandModel h = HandModel::barrett();
    EXPECT_EQ(h.name(), "barrett-override");
    EXPECT_EQ(h.source(), path);
    EXPECT_EQ(HandModel::default_hands_dir(), dir);
  }
  // A bad override file is reported with its path, never replaced by the embedded hand.
  write(path, "{\"name\": ");
  {
    ScopedHandsDir env(dir);
    try {
      HandModel::barrett();
      ADD_FAILURE() << "a broken " << path << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  ::unlink(path.c_str());
  ::rmdir(dir.c_str());
}

TEST(EmbeddedHand, DefaultHandsDirNamesWhereItLooked) {
  // A build tree has no share/sqgrasp/hands beside its binaries; the error says what to set.
  ScopedHandsDir env(std::string("/nonexistent/sqgrasp-hands"));
  try {
    const std::string dir = HandModel::default_hands_dir();
    ADD_FAILURE() << "found hand files in a build tree: " << dir;
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("SQGRASP_HANDS_DIR = \"/nonexistent/sqgrasp-hands\" (not a folder)"), std::string::npos)
        << what;
    // share/sqgrasp/hands beside a shared core's lib/, data/hands beside the Python module.
    EXPECT_NE(what.find("hands\" does not exist"), std::string::npos) << what;
  }
}
