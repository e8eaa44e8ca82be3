#pragma once
// Embedded SPIR-V modules. Each library that owns kernels embeds its own folder of
// shaders (cmake/Shaders.cmake: shaders/engine -> engine_shaders(), shaders/net ->
// net_shaders(), ...) and looks its kernels up there, so a kernel found by name belongs to
// the room whose code finds it.
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace occ {

struct ShaderBlob {
  const char* name;  // file name without .comp
  const uint32_t* words;
  std::size_t word_count;
  // The same shader reading its TEXELS inputs from storage buffers (shaders/engine/
  // common.glsl), for bindings past maxTexelBufferElements; nullptr when it has none.
  const ShaderBlob* storage_variant;
};

struct ShaderSet {
  const char* owner;  // the folder under shaders/
  const ShaderBlob* blobs;
  std::size_t count;

  const ShaderBlob* find(std::string_view name) const;  // nullptr when unknown
  // The named module; throws std::logic_error naming the set when it is not there.
  const ShaderBlob& operator[](std::string_view name) const;
};

// shaders/engine: the engine's generic kernels.
const ShaderSet& engine_shaders();

}  // namespace occ
