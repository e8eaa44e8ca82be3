# One test executable per folder under tests/ (tests/engine -> test_engine, ...), each a
# ctest entry of its own. tests/common holds helpers shared by all of them.
find_package(GTest REQUIRED)
file(GLOB common_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(occflow_testing STATIC ${common_srcs})
target_include_directories(occflow_testing PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(occflow_testing PUBLIC GTest::gtest)

set(OCCFLOW_LVP_ICD /usr/share/vulkan/icd.d/lvp_icd.x86_64.json)
set(OCCFLOW_TEST_ENV
    "VK_ICD_FILENAMES=${OCCFLOW_LVP_ICD}"
    "OCCFLOW_TEST_DATA=${CMAKE_SOURCE_DIR}/../shared/data"
    "OCCFLOW_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    "OCCFLOW_BINARY=$<TARGET_FILE:occflow>")

file(GLOB areas LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area_dir ${areas})
  get_filename_component(area ${area_dir} NAME)
  if(NOT IS_DIRECTORY ${area_dir} OR area STREQUAL "common")
    continue()
  endif()
  file(GLOB srcs CONFIGURE_DEPENDS ${area_dir}/*.cpp)
  if(NOT srcs)
    continue()
  endif()
  add_executable(test_${area} ${srcs})
  target_link_libraries(test_${area} PRIVATE occflow_testing GTest::gtest_main ${OCCFLOW_ALL_LAYERS})
  add_dependencies(test_${area} occflow)
  if(OCCFLOW_UNITY)
    set_target_properties(test_${area} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 6)
  endif()
  # gtest, fmt and nlohmann-json parsed once for all test executables (one precompiled
  # header, shared: the targets' flags are the same).
  if(NOT occflow_test_pch)
    set(occflow_test_pch test_${area})
    target_precompile_headers(test_${area} PRIVATE <gtest/gtest.h> <fmt/format.h>
                              <nlohmann/json.hpp> <filesystem> <string> <vector>)
  else()
    target_precompile_headers(test_${area} REUSE_FROM ${occflow_test_pch})
  endif()
  target_compile_definitions(test_${area} PRIVATE OCCFLOW_BINARY_PATH="$<TARGET_FILE:occflow>")
  if(area STREQUAL "reliability")
    continue()  # two entries below, so that ctest -j can run them side by side
  endif()
  add_test(NAME ${area} COMMAND test_${area})
  set_tests_properties(${area} PROPERTIES ENVIRONMENT "${OCCFLOW_TEST_ENV}" TIMEOUT 900)
endforeach()

# docs/RELIABILITY.md: the bad-input catalogue (and config fields), and the fault catalogue.
add_test(NAME reliability COMMAND test_reliability --gtest_filter=-Faults.*)
add_test(NAME reliability_faults COMMAND test_reliability --gtest_filter=Faults.*)
set_tests_properties(reliability reliability_faults PROPERTIES
  ENVIRONMENT "${OCCFLOW_TEST_ENV}" TIMEOUT 900)

# ctest -j starts the longest first (seconds on this 2-core machine), so that a fresh clone,
# with no timings of its own yet, does not end on one long test running alone.
foreach(t_cost reliability_faults:170 reliability:100 infer:95 net:90 learning:85 ops:80
        train:65 ops_validated:55)
  string(REPLACE ":" ";" pair ${t_cost})
  list(GET pair 0 t)
  list(GET pair 1 c)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST ${c})
  endif()
endforeach()

# The conformance suite once more under the Khronos validation layer: any message fails.
if(TARGET test_ops)
  add_test(NAME ops_validated COMMAND test_ops)
  set_tests_properties(ops_validated PROPERTIES
    ENVIRONMENT "${OCCFLOW_TEST_ENV};OCCFLOW_VALIDATE=1;OCCFLOW_CONFORMANCE_QUICK=1" TIMEOUT 900)
endif()
