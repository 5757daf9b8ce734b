// Helpers for fringe's GoogleTest suites (not installed, not linked into the library).
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <functional>
#include <random>
#include <string>

namespace fringe::testing {

/// A random engine seeded from the current test's full name, so a failure replays exactly.
inline std::mt19937_64 TestRng() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "";
  return std::mt19937_64(std::hash<std::string>{}(name));
}

/// The shared folder of real captures. Tests that need it fail (not pass) when it is missing.
inline std::filesystem::path SharedDataDir() { return FRINGE_SHARED_DATA_DIR; }

/// A fresh empty temporary folder named after the current test.
inline std::filesystem::path TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      (std::string("fringe_") + info->test_suite_name() + "_" + info->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace fringe::testing

/// Expects `statement` to throw exactly `ErrorType` with `substring` in its message.
#define EXPECT_THROW_MSG(statement, ErrorType, substring)                              \
  do {                                                                                 \
    try {                                                                              \
      statement;                                                                       \
      ADD_FAILURE() << "expected " #ErrorType " containing \"" << (substring) << "\""; \
    } catch (const ErrorType& e) {                                                     \
      EXPECT_NE(std::string(e.what()).find(substring), std::string::npos)              \
          << "message: " << e.what();                                                  \
    } catch (const std::exception& e) {                                                \
      ADD_FAILURE() << "expected " #ErrorType ", got other exception: " << e.what();   \
    }                                                                                  \
  } while (0)
