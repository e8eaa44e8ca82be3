# libFuzzer targets, one per parser (cmake --preset fuzz && cmake --build build-fuzz).
# The parsers are compiled again here with coverage and ASan instrumentation, so the
# fuzzer sees inside them; OpenCV and the system codecs stay uninstrumented.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "OCCFLOW_FUZZ needs clang++ (libFuzzer); use the 'fuzz' preset")
endif()

set(fuzz_parser_srcs
    ${CMAKE_SOURCE_DIR}/data/types.cpp ${CMAKE_SOURCE_DIR}/data/io_util.cpp
    ${CMAKE_SOURCE_DIR}/data/image_io.cpp ${CMAKE_SOURCE_DIR}/data/flo_io.cpp
    ${CMAKE_SOURCE_DIR}/data/kitti_png.cpp ${CMAKE_SOURCE_DIR}/engine/io/safetensors.cpp
    ${CMAKE_SOURCE_DIR}/net/config.cpp ${CMAKE_SOURCE_DIR}/train/train_config.cpp
    ${CMAKE_SOURCE_DIR}/train/config_json.cpp)
add_library(occflow_fuzz_parsers STATIC ${fuzz_parser_srcs})
target_include_directories(occflow_fuzz_parsers PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_options(occflow_fuzz_parsers PRIVATE -fsanitize=fuzzer-no-link,address)
target_link_libraries(occflow_fuzz_parsers PUBLIC opencv_core opencv_imgcodecs fmt::fmt
                      nlohmann_json::nlohmann_json Vulkan::Headers)

foreach(t flo kitti_png image safetensors train_config)
  add_executable(fuzz_${t} fuzz_${t}.cpp)
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address)
  target_link_libraries(fuzz_${t} PRIVATE occflow_fuzz_parsers)
endforeach()

add_executable(occflow_make_corpus make_corpus.cpp)
target_link_libraries(occflow_make_corpus PRIVATE occflow_data)
