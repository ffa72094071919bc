// Where tests find ../shared/data/broad, and a clear skip when it is absent.
#pragma once

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

#include "test_paths.hpp"

namespace imulab::test {

inline std::string broad_dir() { return std::string(shared_dir()) + "/data/broad"; }
inline std::string broad_trial(const std::string& name) { return broad_dir() + "/" + name + ".hdf5"; }

// Skips the calling test, saying what is missing and where it was looked for.
#define IMULAB_REQUIRE_FILE(path)                                                                 \
  do {                                                                                            \
    if (!std::filesystem::exists(path))                                                           \
      GTEST_SKIP() << "BROAD data not found at " << (path)                                        \
                   << " (the project's shared/ folder must sit beside the clone; see README.md)"; \
  } while (0)

// A file's bytes, and a file made of `bytes`.
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
inline void put_file(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// A fresh directory under the system temp dir, removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::temp_directory_path() / ("imulab-" + std::string(info->test_suite_name()) + "-" +
                                                      info->name() + "-" + std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace imulab::test
