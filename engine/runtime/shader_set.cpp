#include "engine/runtime/shader_set.h"

#include <fmt/format.h>

#include <stdexcept>

namespace occ {

const ShaderBlob* ShaderSet::find(std::string_view name) const {
  for (std::size_t i = 0; i < count; ++i)
    if (name == blobs[i].name) return &blobs[i];
  return nullptr;
}

const ShaderBlob& ShaderSet::operator[](std::string_view name) const {
  if (const ShaderBlob* b = find(name)) return *b;
  throw std::logic_error(fmt::format("no shader {}.comp in shaders/{}", name, owner));
}

}  // namespace occ
