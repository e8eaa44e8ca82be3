#pragma once
// Where the shared real samples live (../shared/data or $OCCFLOW_TEST_DATA). Tests that
// need them call OCCFLOW_REQUIRE_DATA() and skip with a clear message when absent.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace occ::testing {

// Empty path when the data folder is missing.
std::filesystem::path shared_data_dir();
// models/default.safetensors of the source tree ($OCCFLOW_SOURCE_DIR, else the working folder).
std::filesystem::path shipped_model();
// A fresh, empty temporary folder for this test (removed at process exit is not promised).
std::filesystem::path temp_dir(const std::string& tag);

}  // namespace occ::testing

#define OCCFLOW_REQUIRE_DATA(sub)                                                            \
  do {                                                                                       \
    if (occ::testing::shared_data_dir().empty() ||                                           \
        !std::filesystem::exists(occ::testing::shared_data_dir() / (sub)))                   \
      GTEST_SKIP() << "shared test data not found (" << (sub)                                \
                   << "): set OCCFLOW_TEST_DATA or place ../shared/data beside the project"; \
  } while (0)
