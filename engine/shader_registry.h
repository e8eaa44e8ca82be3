#pragma once
// Embedded SPIR-V modules, compiled from shaders/*.comp at build time.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace occ {

struct ShaderBlob {
  const char* name;  // file name without .comp
  const uint32_t* words;
  std::size_t word_count;
};

const ShaderBlob* find_shader(std::string_view name);  // nullptr when unknown
std::size_t shader_count();
const ShaderBlob& shader_at(std::size_t i);

}  // namespace occ
