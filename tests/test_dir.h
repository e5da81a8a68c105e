// A scratch folder per test, under the build tree: ctest runs the tests of
// one binary concurrently, so tests must not share file names.
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace neb::test {

inline std::string test_dir(const std::string& area) {
  const std::string d = std::string(NEB_BINARY_DIR) + "/" + area + "/" +
                        ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace neb::test
