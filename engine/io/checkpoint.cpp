#include "engine/io/checkpoint.h"

#include <fmt/format.h>

#include <cmath>
#include <set>

#include "engine/runtime/transfer.h"

namespace occ {
namespace {

std::string shape_str(const std::vector<int64_t>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(v[i]);
  return s + "]";
}

}  // namespace

void require_training_state(const StFile& file, const std::filesystem::path& path) {
  require_finite(file, path);
  size_t params = 0, with_moments = 0;
  for (const auto& t : file.tensors) {
    if (t.name.rfind("adam.", 0) == 0) continue;
    ++params;
    with_moments += (file.find("adam.m." + t.name) && file.find("adam.v." + t.name)) ? 1 : 0;
  }
  if (with_moments != 0 && with_moments != params)
    throw FileError(
        fmt::format("{}: Adam moments for {} of {} parameters are missing (a damaged training "
                    "checkpoint); refusing to resume with zeroed moments",
                    path.string(), params - with_moments, params));
}

void require_finite(const StFile& file, const std::filesystem::path& path) {
  for (const auto& t : file.tensors) {
    size_t bad = 0;
    for (float v : t.data) bad += std::isfinite(v) ? 0 : 1;
    if (bad)
      throw FileError(fmt::format(
          "{}: tensor '{}' holds {} non-finite value{} (NaN or Inf) of {}; refusing to load it",
          path.string(), t.name, bad, bad == 1 ? "" : "s", t.data.size()));
  }
}

void save_checkpoint(const std::filesystem::path& path, Graph& g,
                     const std::map<std::string, std::string>& metadata, bool with_optimizer) {
  StFile f;
  f.metadata = metadata;
  Context& ctx = g.context();
  for (const auto& p : g.parameters()) {
    std::vector<int64_t> shape = g.parameter_shape(p.name);
    f.add(p.name, shape, download(ctx, p.data));
    if (with_optimizer && p.m.defined()) {
      f.add("adam.m." + p.name, shape, download(ctx, p.m));
      f.add("adam.v." + p.name, shape, download(ctx, p.v));
    }
  }
  if (with_optimizer) f.metadata["adam.step"] = std::to_string(g.adam_step());
  write_safetensors(path, f);
}

void load_into(const StFile& file, const std::filesystem::path& path, Graph& g,
               bool with_optimizer) {
  Context& ctx = g.context();
  std::set<std::string> known;
  for (const auto& p : g.parameters()) {
    known.insert(p.name);
    const StTensor* t = file.find(p.name);
    std::vector<int64_t> want = g.parameter_shape(p.name);
    if (!t) throw FileError(fmt::format("{}: parameter '{}' is missing", path.string(), p.name));
    if (t->shape != want)
      throw FileError(fmt::format("{}: parameter '{}' has shape {}, the model needs {}",
                                  path.string(), p.name, shape_str(t->shape), shape_str(want)));
  }
  for (const auto& t : file.tensors) {
    std::string base = t.name;
    if (base.rfind("adam.m.", 0) == 0 || base.rfind("adam.v.", 0) == 0) base = base.substr(7);
    if (!known.count(base))
      throw FileError(
          fmt::format("{}: tensor '{}' is not a parameter of this model (a checkpoint "
                      "of another configuration?)",
                      path.string(), t.name));
  }
  // All moments or none: a checkpoint written without the optimizer (weights only) starts
  // Adam afresh, said on stderr; one with some moments missing is damaged, and zeroing the
  // rest would silently break the bit-identical resume (docs/TRAINING.md).
  if (with_optimizer)
    require_training_state(file, path);
  else
    require_finite(file, path);
  for (const auto& p : g.parameters()) upload(ctx, p.data, file.find(p.name)->data);
  if (with_optimizer) {
    size_t present = 0, wanted = 0;
    for (const auto& p : g.parameters()) {
      if (!p.m.defined()) continue;
      ++wanted;
      present += (file.find("adam.m." + p.name) && file.find("adam.v." + p.name)) ? 1 : 0;
    }
    const bool have = present == wanted && wanted > 0;
    if (!have && wanted > 0)
      fmt::print(stderr,
                 "note: {}: no optimizer state (a weights-only checkpoint); Adam starts afresh, "
                 "so this run will not match an uninterrupted one bit for bit\n",
                 path.string());
    for (const auto& p : g.parameters()) {
      if (!p.m.defined()) continue;
      if (have) {
        const StTensor* m = file.find("adam.m." + p.name);
        const StTensor* v = file.find("adam.v." + p.name);
        if (m->shape != g.parameter_shape(p.name) || v->shape != g.parameter_shape(p.name))
          throw FileError(
              fmt::format("{}: Adam moments of '{}' have the wrong shape", path.string(), p.name));
        upload(ctx, p.m, m->data);
        upload(ctx, p.v, v->data);
      } else {
        fill(ctx, p.m, 0.0f);
        fill(ctx, p.v, 0.0f);
      }
    }
    auto it = file.metadata.find("adam.step");
    uint64_t step = 0;
    if (have && it != file.metadata.end()) {
      const std::string& v = it->second;
      const bool digits =
          !v.empty() && v.size() <= 12 && v.find_first_not_of("0123456789") == std::string::npos;
      if (!digits)
        throw FileError(
            fmt::format("{}: metadata adam.step '{}' is not a step count (0 to 999999999999)",
                        path.string(), v));
      step = std::stoull(v);
    }
    g.set_adam_step(step);
  }
}

std::map<std::string, std::string> load_checkpoint(const std::filesystem::path& path, Graph& g,
                                                   bool with_optimizer) {
  StFile f = read_safetensors(path);
  load_into(f, path, g, with_optimizer);
  return f.metadata;
}

}  // namespace occ
