// The core's version is pyproject.toml's: the one version source, read here on its own.
#include <agv/version.hpp>

#include <gtest/gtest.h>

#include <fstream>
#include <string>

namespace {

// The value of the first `version = "..."` line of pyproject.toml, or "" when there is none.
std::string pyproject_version() {
  std::ifstream file(AGV_PYPROJECT_PATH);
  const std::string key = "version = \"";
  for (std::string line; std::getline(file, line);) {
    if (line.rfind(key, 0) != 0) continue;
    const std::size_t end = line.find('"', key.size());
    if (end != std::string::npos) return line.substr(key.size(), end - key.size());
  }
  return "";
}

}  // namespace

TEST(Version, IsPyprojects) {
  const std::string expected = pyproject_version();
  ASSERT_FALSE(expected.empty()) << AGV_PYPROJECT_PATH;
  EXPECT_EQ(std::string(agv::version()), expected);
}
