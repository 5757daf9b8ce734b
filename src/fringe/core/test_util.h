// Helpers for fringe's GoogleTest suites (not installed, not linked into the library).
#pragma once

#include "fringe/core/error.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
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

/// The folder of real captures: the environment variable FRINGE_SHARED_DATA_DIR at run time
/// when it is set and not empty, else the folder configured at build time (CMake cache
/// variable of the same name, by default `../shared/data` beside the repository).
inline std::filesystem::path SharedDataDir() {
  const char* env = std::getenv("FRINGE_SHARED_DATA_DIR");
  return (env && *env) ? std::filesystem::path(env) : std::filesystem::path(FRINGE_SHARED_DATA_DIR);
}

/// Whether a missing real capture fails the test (FRINGE_REQUIRE_SHARED_DATA set to anything
/// but "" or "0", as CI sets it) instead of skipping it.
inline bool SharedDataRequired() {
  const char* env = std::getenv("FRINGE_REQUIRE_SHARED_DATA");
  return env && *env && std::string(env) != "0";
}

/// Why a real-capture test cannot run: the folder it looked for and how to provide it.
inline std::string MissingCaptureMessage(const std::filesystem::path& folder) {
  return "real capture missing: " + folder.string() +
         " (set FRINGE_SHARED_DATA_DIR to the folder that holds the captures; see the README, "
         "\"Real captures\"; FRINGE_REQUIRE_SHARED_DATA=1 makes this a failure)";
}

/// The name every test suite that reads a real capture carries, so that CTest can run those
/// tests as entries of their own (`<module>/<name>/real-capture`) and report them as skipped.
inline constexpr const char* kRealCaptureSuiteMarker = "RealCapture";

/// True when the running test's suite name carries kRealCaptureSuiteMarker.
inline bool InRealCaptureSuite() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return info &&
         std::string(info->test_suite_name()).find(kRealCaptureSuiteMarker) != std::string::npos;
}

/// The message of the InvalidArgumentError `f` throws, or "(no InvalidArgumentError)": for
/// EXPECT_EQ / EXPECT_THAT on a message, or a lambda that returns one.
inline std::string ErrorMessage(const std::function<void()>& f) {
  try {
    f();
  } catch (const InvalidArgumentError& e) {
    return e.what();
  }
  return "(no InvalidArgumentError)";
}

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

/// Declares `const std::filesystem::path folder` = the real capture `name` inside
/// SharedDataDir(), or ends the test when that folder is missing: a skip naming the folder,
/// or a failure under FRINGE_REQUIRE_SHARED_DATA. Use it first thing in a test whose suite
/// name contains "RealCapture" (checked, so that the test's CTest entry can report the skip).
#define FRINGE_REQUIRE_SHARED_CAPTURE(folder, name)                                        \
  const std::filesystem::path folder = ::fringe::testing::SharedDataDir() / (name);        \
  if (!::fringe::testing::InRealCaptureSuite()) {                                          \
    FAIL() << "a test that reads a real capture belongs to a suite whose name contains \"" \
           << ::fringe::testing::kRealCaptureSuiteMarker << "\"";                          \
  }                                                                                        \
  if (!std::filesystem::is_directory(folder)) {                                            \
    if (::fringe::testing::SharedDataRequired()) {                                         \
      FAIL() << ::fringe::testing::MissingCaptureMessage(folder);                          \
    } else {                                                                               \
      GTEST_SKIP() << ::fringe::testing::MissingCaptureMessage(folder);                    \
    }                                                                                      \
  }
