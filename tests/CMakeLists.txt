# One test executable per folder under tests/ (tests/engine -> test_engine, ...), each a
# ctest entry of its own. tests/common holds helpers shared by all of them.
find_package(GTest REQUIRED)
file(GLOB common_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(occflow_testing STATIC ${common_srcs})
target_include_directories(occflow_testing PUBLIC ${CMAKE_SOURCE_DIR})
target_link_libraries(occflow_testing PUBLIC GTest::gtest)

# The lavapipe the suite runs on: Debian 12's Mesa 22.3, or another one's manifest
# (-DOCCFLOW_LVP_ICD=$(scripts/mesa25.sh) runs it on Mesa 25.0.7; docs/BENCH.md).
set(OCCFLOW_LVP_ICD /usr/share/vulkan/icd.d/lvp_icd.x86_64.json
    CACHE FILEPATH "lavapipe's Vulkan ICD manifest for the test suite")
# LP_NUM_THREADS=1: ctest -j$(nproc) runs a test a core, and two lavapipe thread pools on
# the same cores slow each other about 2x (net and train side by side: 222 s with lavapipe's
# default threads, 109 s with one each).
# LP_NATIVE_VECTOR_WIDTH=256: the suite takes lavapipe's default width on every host (512
# bits, occflow's choice on AVX-512 CPUs, builds pipelines ~1.5x slower; conv2d_512 below
# checks the kernels there).
set(OCCFLOW_TEST_ENV_NO_WIDTH
    "VK_ICD_FILENAMES=${OCCFLOW_LVP_ICD}"
    "LP_NUM_THREADS=1"
    "OCCFLOW_TEST_DATA=${CMAKE_SOURCE_DIR}/../shared/data"
    "OCCFLOW_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
    "OCCFLOW_BINARY=$<TARGET_FILE:occflow>")
set(OCCFLOW_TEST_ENV ${OCCFLOW_TEST_ENV_NO_WIDTH} "LP_NATIVE_VECTOR_WIDTH=256")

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
  # The distributed tests exist in a build with MPI only (it is optional: CMakeLists.txt).
  if(area STREQUAL "dist" AND NOT (MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE))
    message(STATUS "occflow: no MPI, so no `dist` tests")
    continue()
  endif()
  add_executable(test_${area} ${srcs})
  target_link_libraries(test_${area} PRIVATE occflow_testing GTest::gtest_main ${OCCFLOW_ALL_LAYERS})
  add_dependencies(test_${area} occflow)
  if(OCCFLOW_UNITY)
    set_target_properties(test_${area} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 6)
  endif()
  # The tests drive the libraries (built at -O3) and compare; -O1 shortens their build.
  target_compile_options(test_${area} PRIVATE -O1)
  # gtest, fmt and nlohmann-json parsed once for all test executables (one precompiled
  # header, shared: the targets' flags are the same).
  if(NOT occflow_test_pch)
    set(occflow_test_pch test_${area})
    target_precompile_headers(test_${area} PRIVATE <gtest/gtest.h> <fmt/format.h>
                              <nlohmann/json.hpp> <filesystem> <string> <vector>)
  else()
    target_precompile_headers(test_${area} REUSE_FROM ${occflow_test_pch})
  endif()
  target_compile_definitions(test_${area} PRIVATE OCCFLOW_BINARY_PATH="$<TARGET_FILE:occflow>"
                                                 OCCFLOW_LVP_ICD="${OCCFLOW_LVP_ICD}")
  if(area STREQUAL "reliability")
    continue()  # two entries below, so that ctest -j can run them side by side
  endif()
  add_test(NAME ${area} COMMAND test_${area})
  set_tests_properties(${area} PROPERTIES ENVIRONMENT "${OCCFLOW_TEST_ENV}" TIMEOUT 900)
  if((area STREQUAL "dist" OR area STREQUAL "readme") AND MPIEXEC_EXECUTABLE)
    set_property(TEST ${area} APPEND PROPERTY ENVIRONMENT "OCCFLOW_MPIRUN=${MPIEXEC_EXECUTABLE}")
  endif()
endforeach()

# docs/RELIABILITY.md: the bad-input catalogue (and config fields), and the fault catalogue.
add_test(NAME reliability COMMAND test_reliability --gtest_filter=-Faults.*)
add_test(NAME reliability_faults COMMAND test_reliability --gtest_filter=Faults.*)
set_tests_properties(reliability reliability_faults PROPERTIES
  ENVIRONMENT "${OCCFLOW_TEST_ENV}" TIMEOUT 900)

# The suites that run on SwiftShader too (docs/BENCH.md has each one's time there).
set(OCCFLOW_SWIFTSHADER_AREAS ops loss net train engine)
# Left to lavapipe (CI time): Model.SwappingFramesSwapsTheFlows takes 48 s there (its convs
# on the plain kernels: SwiftShader's subgroups of 4 cannot run the packed ones), 12 s on
# lavapipe; the refinement's finite differences (30 s) and the eight switch combinations
# (12 s) compose the ops that swiftshader_ops checks one by one, as the gradient checks
# without refinement and of the final block still do there.
set(OCCFLOW_SWIFTSHADER_ARGS_net
    --gtest_filter=-Model.SwappingFramesSwapsTheFlows:ModelGradient.RefinementOnMatchesFiniteDifferences:Switches.AllEightCombinationsRun)
# Of the engine's tests, the graph mechanics and the optimizer (adam.comp's vector reads and
# stores on a driver without 64-bit integers).
set(OCCFLOW_SWIFTSHADER_ARGS_engine --gtest_filter=Graph.*:Adam.*)


# The conformance suite once more under the Khronos validation layer: any message fails.
if(TARGET test_ops)
  add_test(NAME ops_validated COMMAND test_ops)
  set_tests_properties(ops_validated PROPERTIES
    ENVIRONMENT "${OCCFLOW_TEST_ENV};OCCFLOW_VALIDATE=1;OCCFLOW_CONFORMANCE_QUICK=1" TIMEOUT 900)
  # And as on a minimal device (engine/runtime/context.h): the Vulkan minimum limits (texel
  # bindings past 65,536 texels take the storage-buffer variants, 256-byte alignments) and
  # a discrete GPU's memory (staging copies for every upload, download and fill).
  add_test(NAME ops_min_limits COMMAND test_ops)
  set_tests_properties(ops_min_limits PROPERTIES
    ENVIRONMENT
    "${OCCFLOW_TEST_ENV};OCCFLOW_MIN_LIMITS=1;OCCFLOW_FORCE_STAGING=1;OCCFLOW_CONFORMANCE_QUICK=1"
    TIMEOUT 900)
  # The conv kernels at lavapipe's other width (engine/runtime/lavapipe_width.h: occflow
  # takes 512 bits on AVX-512 CPUs): 16-lane workgroups on 16-wide subgroups (the suite's
  # 256 bits run 8 lanes on 8), on any host (LLVM splits the vectors where the CPU lacks
  # AVX-512).
  add_test(NAME conv2d_512 COMMAND test_ops --gtest_filter=*conv2d*)
  set_tests_properties(conv2d_512 PROPERTIES
    ENVIRONMENT "${OCCFLOW_TEST_ENV_NO_WIDTH};LP_NATIVE_VECTOR_WIDTH=512;OCCFLOW_CONFORMANCE_QUICK=1"
    TIMEOUT 900)
endif()
if(TARGET test_engine)
  add_test(NAME engine_staging COMMAND test_engine)
  set_tests_properties(engine_staging PROPERTIES
    ENVIRONMENT "${OCCFLOW_TEST_ENV};OCCFLOW_FORCE_STAGING=1;OCCFLOW_MIN_LIMITS=1" TIMEOUT 900)
endif()

# A second Vulkan implementation, SwiftShader (scripts/swiftshader.sh fetches it): the
# conformance suite and the loss, net and train tests on it. Skipped, saying why, where the
# driver is not there.
set(OCCFLOW_SWIFTSHADER_ICD "$ENV{HOME}/.cache/occflow/swiftshader/usr/lib/chromium/vk_swiftshader_icd.json"
    CACHE FILEPATH "SwiftShader's Vulkan ICD manifest (scripts/swiftshader.sh)")
string(REPLACE "VK_ICD_FILENAMES=${OCCFLOW_LVP_ICD}" "VK_ICD_FILENAMES=${OCCFLOW_SWIFTSHADER_ICD}"
       OCCFLOW_SWIFTSHADER_ENV "${OCCFLOW_TEST_ENV}")
foreach(area ${OCCFLOW_SWIFTSHADER_AREAS})
  if(TARGET test_${area})
    add_test(NAME swiftshader_${area}
             COMMAND ${CMAKE_SOURCE_DIR}/tests/on_driver.sh ${OCCFLOW_SWIFTSHADER_ICD}
                     $<TARGET_FILE:test_${area}> ${OCCFLOW_SWIFTSHADER_ARGS_${area}})
    set_tests_properties(swiftshader_${area} PROPERTIES ENVIRONMENT "${OCCFLOW_SWIFTSHADER_ENV}"
                         SKIP_RETURN_CODE 77 TIMEOUT 900)
  endif()
endforeach()

# ctest -j starts the longest first (seconds on this 2-core machine), so that a fresh clone,
# with no timings of its own yet, does not end on one long test running alone.
foreach(t_cost dist:110 reliability_faults:170 adapt:130 reliability:100 infer:95 net:90 learning:85 ops:80
        train:65 ops_min_limits:60 ops_validated:55 swiftshader_net:55 swiftshader_train:35
        conv2d_512:60 engine_staging:30 swiftshader_ops:30)
  string(REPLACE ":" ";" pair ${t_cost})
  list(GET pair 0 t)
  list(GET pair 1 c)
  if(TEST ${t})
    set_tests_properties(${t} PROPERTIES COST ${c})
  endif()
endforeach()
