cmake_minimum_required(VERSION 3.25)
project(occflow VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(OCCFLOW_WERROR "Treat warnings as errors" OFF)
option(OCCFLOW_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(OCCFLOW_TESTS "Build the test suite" ON)
option(OCCFLOW_MPI "Data-parallel training over MPI, when MPI is found" ON)
# Unity builds of the libraries and the test executables (their files share heavy headers:
# OpenCV, json, gtest): a fresh build shorter on 2 cores. Off for quicker incremental
# builds. Not the CLI's or the conformance suites' files (each holds file-local names that
# its neighbours share).
option(OCCFLOW_UNITY "Unity-build the libraries and the test executables" ON)
set(OCCFLOW_UNITY_LAYERS occflow_engine occflow_reference occflow_data occflow_net occflow_loss
    occflow_viz occflow_dist occflow_train)

add_compile_options(-Wall -Wextra)
if(OCCFLOW_WERROR)
  add_compile_options(-Werror)
endif()

find_package(Vulkan REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio video)
set(OCCFLOW_OPENCV_LIBS ${OpenCV_LIBS})  # the optional lookup below replaces OpenCV_LIBS
find_package(OpenCV QUIET COMPONENTS optflow)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
if(OCCFLOW_MPI)
  find_package(MPI COMPONENTS CXX)
endif()
if(NOT MPI_CXX_FOUND)
  message(STATUS "occflow: no MPI; `occflow train` runs on one process (scripts/setup.sh "
                 "installs Open MPI for the distributed mode)")
endif()
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
find_program(SPIRV_VAL spirv-val REQUIRED)

include(cmake/Shaders.cmake)
# Each library embeds the kernels of its own folder under shaders/.
occflow_add_shaders(occflow_engine_shaders ${CMAKE_SOURCE_DIR}/shaders/engine engine_shaders)
occflow_add_shaders(occflow_net_shaders ${CMAKE_SOURCE_DIR}/shaders/net net_shaders)
occflow_add_shaders(occflow_loss_shaders ${CMAKE_SOURCE_DIR}/shaders/loss loss_shaders)
occflow_add_shaders(occflow_viz_shaders ${CMAKE_SOURCE_DIR}/shaders/viz viz_shaders)

# One library per layer; arrows point down only (docs/ARCHITECTURE.md). A layer with no
# sources yet is an interface library, so every target can always link every layer.
function(occflow_layer name dir)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/*.cpp)
  if(srcs)
    add_library(${name} STATIC ${srcs})
    if(OCCFLOW_UNITY AND name IN_LIST OCCFLOW_UNITY_LAYERS)
      set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
    endif()
    target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
    target_link_libraries(${name} PUBLIC ${ARGN})
  else()
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${CMAKE_SOURCE_DIR})
    target_link_libraries(${name} INTERFACE ${ARGN})
  endif()
endfunction()

# These ops' files name their push-constant blocks and constants alike (file-local).
set_source_files_properties(
  engine/ops/reduce.cpp engine/ops/moments_norm.cpp engine/ops/pool.cpp engine/ops/resize.cpp
  engine/ops/warp.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
occflow_layer(occflow_engine engine occflow_engine_shaders Vulkan::Vulkan fmt::fmt Threads::Threads)
occflow_layer(occflow_reference reference occflow_engine)
# The ranks of a distributed run (MPI's world, or one rank in a build without MPI).
occflow_layer(occflow_dist dist fmt::fmt Threads::Threads)
if(MPI_CXX_FOUND)
  target_compile_definitions(occflow_dist PRIVATE OCCFLOW_WITH_MPI=1)
  target_link_libraries(occflow_dist PRIVATE MPI::MPI_CXX)
endif()
occflow_layer(occflow_conformance conformance occflow_engine occflow_reference
              nlohmann_json::nlohmann_json)
occflow_layer(occflow_data data ${OCCFLOW_OPENCV_LIBS} nlohmann_json::nlohmann_json fmt::fmt Threads::Threads)
# DeepFlow and TV-L1 (`occflow eval`) need opencv-contrib's optflow module, when installed.
if(TARGET opencv_optflow)
  target_compile_definitions(occflow_data PRIVATE OCCFLOW_HAVE_OPTFLOW=1)
  target_link_libraries(occflow_data PUBLIC opencv_optflow)
endif()
occflow_layer(occflow_net net occflow_engine occflow_net_shaders nlohmann_json::nlohmann_json)
occflow_layer(occflow_loss loss occflow_net occflow_loss_shaders)
occflow_layer(occflow_viz viz occflow_engine occflow_data occflow_viz_shaders)
occflow_layer(occflow_train train occflow_loss occflow_data occflow_viz occflow_dist)
# The conformance suites run the kernels of every room that owns some (loss, net, viz).
target_link_libraries(occflow_conformance PUBLIC occflow_loss occflow_viz)

# Conformance suites register themselves statically: link the whole archive.
set(OCCFLOW_ALL_LAYERS occflow_engine occflow_reference
    "$<LINK_LIBRARY:WHOLE_ARCHIVE,occflow_conformance>" occflow_data occflow_net occflow_loss occflow_viz occflow_dist occflow_train)

file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tools/*.cpp)
add_executable(occflow ${tool_srcs})
target_link_libraries(occflow PRIVATE ${OCCFLOW_ALL_LAYERS} CLI11::CLI11 nlohmann_json::nlohmann_json)
# The CLI's files only parse flags and call the libraries (where the work is, at -O3):
# -O1 halves their build, the longest of the project (CLI11 is header-only).
target_compile_options(occflow PRIVATE -O1)  # after the build type's -O3, so it wins
# Where the shipped model (models/default.safetensors) is found when not beside the binary.
target_compile_definitions(occflow PRIVATE OCCFLOW_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Every tools/cmd_*.cpp includes the header-only CLI11, fmt and nlohmann-json: parsed once
# into a precompiled header instead of in each file (most of the CLI's build time).
target_precompile_headers(occflow PRIVATE <CLI/CLI.hpp> <fmt/format.h> <nlohmann/json.hpp>
                          <filesystem> <string> <vector>)

if(OCCFLOW_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(OCCFLOW_FUZZ)
  add_subdirectory(fuzz)
endif()
