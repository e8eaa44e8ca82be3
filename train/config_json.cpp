#include "train/config_json.h"

namespace occ::train {

using net::ConfigError;
using nlohmann::json;

void only(const json& j, const std::string& path, std::initializer_list<const char*> keys) {
  if (!j.is_object()) throw ConfigError(fmt::format("config field '{}' must be an object", path));
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (const char* k : keys) ok = ok || it.key() == k;
    if (!ok) throw ConfigError(fmt::format("unknown config field '{}{}'", path, it.key()));
  }
}

void lambdas_from_json(const json& l, const std::string& p, loss::Lambdas& c) {
  only(l, p, {"photo", "census", "inpaint", "smooth", "smooth_edge", "multiscale"});
  field(l, p, "photo", c.photo);
  field(l, p, "census", c.census);
  field(l, p, "inpaint", c.inpaint);
  field(l, p, "smooth", c.smooth);
  field(l, p, "smooth_edge", c.smooth_edge);
  field(l, p, "multiscale", c.multiscale);
}

// smooth_edge and multiscale (not SPEC) only where set, so a SPEC config reads back as it was.
json lambdas_to_json(const loss::Lambdas& l) {
  json j = {{"photo", l.photo}, {"census", l.census}, {"inpaint", l.inpaint}, {"smooth", l.smooth}};
  if (l.smooth_edge != 0) j["smooth_edge"] = l.smooth_edge;
  if (l.multiscale != 0) j["multiscale"] = l.multiscale;
  return j;
}

}  // namespace occ::train
